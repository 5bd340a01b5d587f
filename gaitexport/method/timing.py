"""The cycle's timing (paper §3.2, step 5 of the retargeting): its duration and speed from the
database's walks with measured timing.

The duration is the distance travelled per cycle over the speed, the distance per cycle being the
step times the stride-per-step ratio of the measured walks nearest in stance and step (the speed
donors, :func:`speed_donors`); the speed is the hypothesis's, or a cadence's or a Froude number's,
else by dynamic similarity over the same donors (:func:`default_duration`). Nominal, time-normalised
walks give shape, never timing. Where the feet are planted, the stride is then set again from them
(:func:`gaitexport.method.contacts.timed_by_stride`).

The donors are matched in stance height and step over the leg, jointly (:data:`SPEED_BANDWIDTHS`):
the step over the leg stands for the Froude number, which a walk given no speed does not have yet
(dynamically similar walks have equal relative strides). Over the 72 walks of the default database
with measured timing, rebuilt by subject, the speed generated over the one measured is 1.040 on
average (SD 0.296), where the stride per step from the walks nearest in step and the duration from
those nearest in stance gave 1.095 (SD 0.304); donors nearest in stance and Froude number (the Froude
number solved with the speed it gives) gave 1.09-1.16 (SD 0.30-0.41). What stays is the HDM05 adults'
sneaking: at their stance and step, walkers of other databases go twice as fast (their ratios 1.26-2.23;
the others' 0.94, SD 0.13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HypothesisError
from ..units import CM, GRAVITY
from .choice import DEFAULT_BLEND, donors_of, joint_choice
from .hypotheses import MAX_FROUDE, RUNNING_FROUDE, froude_number

if TYPE_CHECKING:
    from ..database.walks import WalkPool
    from .hypotheses import Hypotheses

__all__ = ["Timing", "timing_of", "default_duration", "speed_donors", "check_froude", "SPEED_BANDWIDTHS"]

SPEED_BANDWIDTHS = {"stance_height": 0.05, "step": 0.05}
"""The speed donors' kernel (:func:`speed_donors`): standard deviations, leg lengths, in stance height
and in step: the z and x axes' own bandwidths (:data:`gaitexport.method.choice.BANDWIDTHS`). By
leave-one-subject-out the RMS of the log of the generated over the measured speed is 0.236 (0.250 with
the former donors); a grid of stance 0.01-0.08 x step 0.03-0.12 has its least, 0.223 (mean 1.016, SD
0.267), at its edge (0.01 in stance), narrower than any kernel of the method and, for Lucy's 35 cm step,
half of the weight from a sneaking adult and a speed of 0.50 m/s: not taken."""


@dataclass(frozen=True)
class Timing:
    """How a retargeted walk's duration and speed were set.

    Attributes
    ----------
    how : str
        In words, naming the walks the speed came from.
    donors : list of dict
        The walks with measured timing that gave the speed (``walk``, ``subject``, ``stance_class``,
        ``weight``), or that gave the stride per step when the speed or cadence was given.
    froude : float
        The speed's Froude number ``v^2 / (g leg)``.
    """

    how: str
    donors: list[dict[str, Any]]
    froude: float


def speed_donors(walks: WalkPool, step: float, stance_height: float, leg: float,
                 blend: int = DEFAULT_BLEND) -> tuple[WalkPool, np.ndarray, np.ndarray]:
    """The walks with measured timing that give a walk its speed: the pool of them, and the positions in
    it and weights of the ``blend`` nearest in stance height and step over the leg, jointly
    (:func:`gaitexport.method.choice.joint_choice`, :data:`SPEED_BANDWIDTHS`; kept by that pool, read-only).

    Raises
    ------
    HypothesisError
        A pool without a walk of measured timing.
    """
    timed = walks.timed
    if not len(timed):
        raise HypothesisError("database", "timing", "no walk with measured timing",
                              "give --speed, or a database with overground or treadmill walks")

    def make() -> tuple[np.ndarray, np.ndarray]:
        chosen = joint_choice(timed, {"stance_height": stance_height, "step": step}, leg, blend, SPEED_BANDWIDTHS)
        for array in chosen:
            array.setflags(write=False)
        return chosen

    return (timed, *timed.remembered("speed_donors", (step, stance_height, leg, blend), make))


def _stride_per_step(walks: WalkPool, step: float, stance_height: float, leg: float,
                     blend: int) -> tuple[float, list[dict[str, Any]]]:
    """Distance travelled per cycle over the step, from the speed donors (:func:`speed_donors`), and
    those walks (the pool keeps the last one, list and all: a validation asks twice per walk; copy the
    list before handing it on)."""
    def make() -> tuple[float, list[dict[str, Any]]]:
        timed, indices, weights = speed_donors(walks, step, stance_height, leg, blend)
        ratio = float(weights @ (timed.speed[indices] * timed.duration[indices] / timed.step[indices]))
        return ratio, donors_of(timed, indices, weights)["donors"]

    return walks.remembered("stride", (step, stance_height, leg, blend), make)


def default_duration(walks: WalkPool, leg: float, stance_height: float, step: float,
                     blend: int = DEFAULT_BLEND) -> Timing:
    """The cycle duration of a target given no speed, cadence nor Froude number: dynamic similarity.

    Dynamically similar walks (equal Froude numbers) have equal dimensionless cycle durations
    ``T sqrt(g / leg)``; that of the target is the kernel-weighted mean over the speed donors, the walks
    with measured timing nearest in stance and step (:func:`speed_donors`). The speed follows from the
    step: distance per cycle over this duration.

    Parameters
    ----------
    walks : WalkPool
    leg, stance_height, step : float
        The target's femur + tibia, stance height and step, metres.
    blend : int
        Walks blended (1: the nearest only).

    Returns
    -------
    Timing
        ``froude`` holds the dimensionless duration here; :func:`timing_of` replaces it by the
        Froude number of the resulting speed. (The timed pool keeps the last one: a sweep asks the
        same of every hypothesis of one step.)
    """
    similar = _kept_duration(walks, leg, stance_height, step, blend)
    return replace(similar, donors=[dict(donor) for donor in similar.donors])


def _kept_duration(walks: WalkPool, leg: float, stance_height: float, step: float, blend: int) -> Timing:
    """:func:`default_duration` as the pool of the walks with measured timing keeps it (its donors
    the kept list: copy it before handing it on)."""
    timed, _, _ = speed_donors(walks, step, stance_height, leg, blend)
    return timed.remembered("duration", (leg, stance_height, step, blend),
                            lambda: _similar_duration(walks, leg, stance_height, step, blend))


def _similar_duration(walks: WalkPool, leg: float, stance_height: float, step: float, blend: int) -> Timing:
    """:func:`default_duration` from a pool with walks of measured timing."""
    timed, indices, weights = speed_donors(walks, step, stance_height, leg, blend)
    tau = float(weights @ (timed.duration[indices] * np.sqrt(GRAVITY / timed.leg_length[indices])))
    donors = donors_of(timed, indices, weights)
    named = ", ".join(f"{d['walk']} {d['weight']:.2f}" for d in donors["donors"][:5])
    more = len(donors["donors"]) - 5
    how = (f"dynamic similarity, matched in stance and step: cycle duration {tau:.3f} sqrt(leg / g), the weighted "
           f"mean of {len(donors['donors'])} walks with measured timing ({named}{f' and {more} more' if more > 0 else ''}; "
           f"{donors['effective_donors']:.1f} effective)")
    return Timing(how, donors["donors"], tau)


def timing_of(walks: WalkPool, hypotheses: Hypotheses, leg: float, blend: int = DEFAULT_BLEND) -> tuple[float, float, Timing]:
    """Step 5 alone, as :func:`retarget` does it: the duration (s), speed (m/s) and how, for
    hypotheses whose stance height is given, on a leg (metres), from a pool's walks with measured
    timing; speed = distance travelled per cycle / duration (the validation's default speed of a
    walk, without the loop it does not need)."""
    stride_per_step, kept_donors = _stride_per_step(walks, hypotheses.step, hypotheses.stance_height, leg, blend)
    stride = stride_per_step * hypotheses.step
    if hypotheses.cadence is None and hypotheses.speed is None and hypotheses.froude is None:
        similar = _kept_duration(walks, leg, hypotheses.stance_height, hypotheses.step, blend)
        duration = similar.froude * math.sqrt(leg / GRAVITY)
        speed = stride / duration
        return duration, speed, Timing(similar.how, [dict(donor) for donor in similar.donors], froude_number(speed, leg))
    stride_donors = [dict(donor) for donor in kept_donors]
    if hypotheses.cadence is not None and hypotheses.speed is None:
        duration = 120.0 / hypotheses.cadence
        timing = Timing("cadence hypothesis; stride from the measured walks nearest in stance and step", stride_donors,
                        froude_number(stride / duration, leg))
        return duration, stride / duration, timing
    if hypotheses.speed is not None:
        speed, timing = hypotheses.speed, Timing("speed hypothesis", stride_donors, froude_number(hypotheses.speed, leg))
    else:
        speed = math.sqrt(hypotheses.froude * GRAVITY * leg)
        timing = Timing("Froude number hypothesis", stride_donors, hypotheses.froude)
    return stride / speed, speed, timing


def check_froude(speed: float, leg: float) -> None:
    """Raise HypothesisError for a speed no walk can reach on this leg (Froude number beyond 1)."""
    froude = froude_number(speed, leg)
    if not froude <= MAX_FROUDE:
        raise HypothesisError("-", "speed", f"{speed:.2f} m/s on a {leg / CM:.1f} cm leg is a Froude number of "
                              f"{froude:.2f}, beyond walking (at most {MAX_FROUDE:g}; humans run above {RUNNING_FROUDE:g})",
                              f"give a speed of at most {math.sqrt(MAX_FROUDE * GRAVITY * leg):.2f} m/s")
