"""A written walk's figures as an outside reader sees them: the UsdSkel joints' world positions, by USD's
own skeleton query (not gaitexport's code), at every time code, and what a gait lab and an animator
read off them (contact points' drift, angle speeds, accelerations, the pelvis's speed, events, the knee).

The contact rule is a marker-height rule: a foot point within 3 mm of the ground is on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

ON_GROUND = 0.003
"""Metres: a foot point this close to the ground counts as on it."""


@dataclass
class Figures:
    """What :func:`read` measures of a walk written as UsdSkel (metres, seconds, degrees)."""

    fps: float
    positions: dict[str, np.ndarray]

    @property
    def frames(self) -> int:
        return len(next(iter(self.positions.values())))

    def joint(self, part: str, side: str = "") -> np.ndarray:
        """(n, 3) world positions of the joint whose name is ``part`` + ``L``/``R`` (or ``Pelvis``)."""
        return self.positions[part + side[:1].upper()]

    def drift(self, part: str, side: str, height: float = ON_GROUND) -> float:
        """A foot point's largest horizontal travel while within ``height`` of the ground, metres."""
        point = self.joint(part, side)
        on = point[:, 2] <= height
        worst, start = 0.0, None
        for k in range(len(on) + 1):
            if k < len(on) and on[k]:
                start = k if start is None else start
            elif start is not None:
                worst = max(worst, float(np.linalg.norm(point[start:k, :2] - point[start, :2], axis=1).max()))
                start = None
        return worst

    def _angle(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
        u, w = b - a, d - c
        cosine = np.sum(u * w, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))

    def knee(self, side: str) -> np.ndarray:
        """(n,) knee flexion, degrees: the thigh (hip to knee) against the shank (knee to ankle)."""
        return self._angle(self.joint("Hip", side), self.joint("Knee", side), self.joint("Knee", side),
                           self.joint("Ankle", side))

    def ankle(self, side: str) -> np.ndarray:
        """(n,) the shank (knee to ankle) against the sole (heel to ball), degrees."""
        return self._angle(self.joint("Knee", side), self.joint("Ankle", side), self.joint("Heel", side),
                           self.joint("Ball", side))

    def peak_speed(self, angle: np.ndarray) -> float:
        """The largest speed of an (n,) angle, degrees per second."""
        return float(np.abs(np.diff(angle)).max() * self.fps)

    def peak_acceleration(self) -> float:
        """The largest acceleration of any joint, m/s^2 (second differences)."""
        return max(float(np.linalg.norm(np.diff(p, n=2, axis=0), axis=1).max()) * self.fps**2
                   for p in self.positions.values())

    def pelvis_speed_range(self) -> float:
        """The pelvis's forward speed range over its mean."""
        root = self.joint("Pelvis")
        travel = root[-1, :2] - root[0, :2]
        speed = np.diff(root[:, :2], axis=0) @ (travel / np.linalg.norm(travel)) * self.fps
        return float(np.ptp(speed) / speed.mean())

    def lowest(self) -> float:
        """The lowest height of any joint, metres."""
        return float(min(p[:, 2].min() for p in self.positions.values()))

    def strikes(self, side: str) -> list[float]:
        """Seconds of a foot's heel-down: the first frames with its heel within :data:`ON_GROUND`."""
        on = self.joint("Heel", side)[:, 2] <= ON_GROUND
        return [k / self.fps for k in range(1, len(on)) if on[k] and not on[k - 1]]

    def offs(self, side: str) -> list[float]:
        """Seconds of a foot's toe-up: the first frames with its toe tip above :data:`ON_GROUND` after it was on."""
        on = self.joint("Toe", side)[:, 2] <= ON_GROUND
        return [k / self.fps for k in range(1, len(on)) if on[k - 1] and not on[k]]

    def knee_peak_after_toe_off(self, side: str) -> float:
        """Fractions of the cycle (from heel-down to heel-down, wrapping for one cycle) from a foot's
        toe-up to its knee's peak flexion."""
        knee, strikes, offs = self.knee(side), self.strikes(side), self.offs(side)
        start = int(round(strikes[0] * self.fps))
        period = int(round((strikes[1] - strikes[0]) * self.fps)) if len(strikes) > 1 else len(knee)
        window = np.concatenate([knee, knee])[start:start + period]
        off = next(int(round(o * self.fps)) for o in offs + [o + len(knee) / self.fps for o in offs] if o > strikes[0])
        return (int(np.argmax(window)) - (off - start)) / period

    def knee_mid_stance(self, side: str) -> float:
        """A knee's least flexion over 0.15-0.45 of the cycle after its heel-down, degrees."""
        knee, strikes = self.knee(side), self.strikes(side)
        start = int(round(strikes[0] * self.fps))
        period = int(round((strikes[1] - strikes[0]) * self.fps)) if len(strikes) > 1 else len(knee)
        window = np.concatenate([knee, knee])[start:start + period]
        return float(window[int(0.15 * period):int(0.45 * period) + 1].min())


def read(path: Path) -> Figures:
    """The figures of a UsdSkel walk (.usda/.usdc) written by gaitexport, through USD's own API."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    skeleton = next(UsdSkel.Skeleton(prim) for prim in stage.Traverse() if prim.IsA(UsdSkel.Skeleton))
    query = UsdSkel.Cache().GetSkelQuery(skeleton)
    names = [str(joint).split("/")[-1] for joint in query.GetJointOrder()]
    first, last = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
    frames = np.array([[np.array(m.ExtractTranslation()) for m in
                        query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(t)))]
                       for t in range(first, last + 1)])
    return Figures(stage.GetTimeCodesPerSecond(), {name: frames[:, k] for k, name in enumerate(names)})
