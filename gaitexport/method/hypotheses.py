"""The locomotor hypotheses of a walk (step, spacing, stance height, speed) and the limits of walking.

SI units: metres, metres per second. The command line converts its centimetres once, before these
are made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import HypothesisError
from ..units import CM, GRAVITY

__all__ = ["Hypotheses", "froude_number", "MIN_STEP_RATIO", "MAX_FROUDE", "RUNNING_FROUDE", "SPEED_RANGE"]


MIN_STEP_RATIO = 0.05
"""The shortest step, as a fraction of the leg length (femur + tibia): shorter is shuffling in place."""
MAX_FROUDE = 1.0
"""The largest Froude number ``v^2 / (g leg)`` of a walk: beyond 1, gravity cannot hold the body on
its arc over the stance leg (the inverted pendulum's limit; Alexander 1989)."""
RUNNING_FROUDE = 0.5
"""Above this Froude number humans choose to run (walk-run transition near 0.5; Alexander 1989)."""
SPEED_RANGE = (0.01, 10.0)
"""Walking speeds accepted, m/s: a centimetre a second (a 70 cm stride takes 70 s) to ten metres a
second (beyond any walk: the Froude limit refuses far less on a human's legs)."""


@dataclass(frozen=True)
class Hypotheses:
    """Locomotor hypotheses, SI units.

    Attributes
    ----------
    step : float
        Step length: the ankle's x extent over the cycle, metres.
    spacing : float
        Foot spacing: twice the ankle's lateral distance from the walking axis in support, metres.
    stance_height : float or None
        Pelvis-to-ankle height at the reference stance, metres (None: the target's rest stance).
    speed : float or None
        Walking speed, m/s.
    cadence : float or None
        Steps per minute (used when no speed is given).
    froude : float or None
        ``v^2 / (g leg)`` (used when neither speed nor cadence is given).
    """

    step: float
    spacing: float
    stance_height: float | None = None
    speed: float | None = None
    cadence: float | None = None
    froude: float | None = None

    def check(self) -> None:
        """Raise HypothesisError for values that cannot describe a walk: not positive (a spacing may be 0),
        not finite, or a speed outside :data:`SPEED_RANGE`."""
        for name in ("step", "spacing", "stance_height", "speed", "cadence", "froude"):
            value = getattr(self, name)
            if value is None:
                continue
            if not (math.isfinite(value) and (value > 0 or (name == "spacing" and value == 0))):
                unit = {"speed": " m/s", "cadence": " steps/min", "froude": ""}.get(name, " cm")
                shown = value / CM if unit == " cm" else value
                raise HypothesisError("-", name, f"{shown:g}{unit} is not a positive value",
                                      f"give a {name.replace('_', ' ')} greater than 0")
        low, high = SPEED_RANGE
        if self.speed is not None and not low <= self.speed <= high:
            raise HypothesisError("-", "speed", f"{self.speed:g} m/s is outside {low:g}-{high:g}",
                                  "give a walking speed within it")


def froude_number(speed: float, leg: float) -> float:
    """``v^2 / (g leg)`` of a walk at ``speed`` (m/s) on legs of ``leg`` (femur + tibia, metres)."""
    return speed**2 / (GRAVITY * leg)
