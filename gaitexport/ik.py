"""Inverse kinematics of the 11-DOF chain with biomechanical secondary tasks (paper §3.4).

Per frame, warm-started from the previous frame's solution (the first from the reference stance),
the solver iterates the paper's equation (1)::

    dtheta = J+ dX + alpha (I - J+ J) delta

until both ankles are within ``tolerance`` (0.1 mm) of their targets, or an iteration cap (then
the frame is flagged as not converged). ``J`` is the analytic 6 x 11 Jacobian of the two ankles.

* Minimum rotational kinetic energy: ``J+`` is the pseudo-inverse weighted by the joint-space
  inertia ``M`` of the chain, ``J+ = W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1`` with
  ``W = (1 - w) mean(diag M) I + w M`` (``w`` = ``weight_energy``): among the joint motions that
  move the ankles as asked, the one of least kinetic energy ``dtheta^T M dtheta / 2``. ``M`` comes
  from Winter's (2009, Table 4.1) segment table scaled to the segment lengths: thigh 10.0 % of
  body mass, centre of mass 0.433 of its length from the hip, radius of gyration 0.323; shank
  4.65 %, 0.433, 0.302; the foot's 1.45 % as a point mass at the ankle; and the head, arms and
  trunk (HAT, 67.8 %, 0.626, 0.496) that the pelvis carries, of length 0.59 of the leg, which is
  what makes pelvis motion costly. Axial radii of gyration are 0.1 of the length (slender
  segments); body mass cancels out. ``M`` is updated every ``inertia_every`` frames. The default
  weight is 0.5: at 1, the axial rotation of the hip, nearly free of inertia, takes up the motion
  and drifts to anatomically odd poses (tens of degrees) on ordinary gait.
* Damped least squares (``lambda``) near singular poses (the knee straight): ``lambda^2`` rises
  from 0 as the smallest singular value of ``J W^-1/2`` falls under ``damping_threshold``
  (Nakamura & Hanafusa 1986); the largest damping of each frame is reported.
* ``delta`` is the sum of the secondary tasks, each with its weight:
  joint limits, the gradient of ``sum((max - min)^2 / (4 (max - q)(q - min)))`` (Zghal et al.
  1990), which grows without bound at the limits; and the reference stance, ``-(q - q_rest)`` on
  the pelvis and hip DOFs, which keeps the pelvis inclination near its reference (the paper notes
  it stays constant). No output angle ever leaves its limits: steps are clipped to them.

Targets beyond the leg's reach are an error naming the frame and the shortfall, or, with
``on_unreachable="closest"``, the closest reachable pose with its error reported.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .errors import SolveError
from .skeleton import DOF_AXES, DOF_NAMES, N_DOF, Skeleton

__all__ = ["IKSettings", "IKResult", "solve", "WINTER"]

WINTER = {
    # segment: (mass fraction of body mass, centre of mass from proximal / length, radius of gyration / length)
    "hat": (0.678, 0.626, 0.496),
    "thigh": (0.100, 0.433, 0.323),
    "shank": (0.0465, 0.433, 0.302),
    "foot": (0.0145, None, None),
}
"""Winter (2009), Biomechanics and Motor Control of Human Movement, Table 4.1 (HAT: head, arms and
trunk, from the greater trochanter to the glenohumeral joint)."""
HAT_TO_LEG = 0.59
"""HAT length / leg length: 0.288 / 0.491 of stature in Winter's segment proportions (Fig. 4.1)."""
_AXIAL_GYRATION = 0.1
_STANCE_DOFS = np.array([0, 1, 2, 3, 4, 5, 7, 8, 9])


@dataclass(frozen=True)
class IKSettings:
    """Solver settings (SI units).

    Attributes
    ----------
    tolerance : float
        Effector error to reach, metres (0.1 mm).
    max_iterations, max_iterations_first : int
        Iteration caps per frame (the first frame starts farther away).
    null_gain : float
        ``alpha`` of equation (1).
    weight_limits, weight_energy, weight_stance : float
        Weights of the secondary tasks (``weight_energy`` in [0, 1]).
    damping_threshold, damping_max : float
        Damped least squares: the singular value under which damping starts, and the largest
        damping ``lambda``.
    limit_margin : float
        Fraction of a DOF's range within which its limit counts as active (reported).
    max_task_step, max_joint_step, max_null_step : float
        Per iteration: the largest ankle displacement asked (m), the largest joint step of the
        primary task and of the secondary tasks (rad). They keep Newton's steps in the region
        where the linearisation holds and the limit gradient, unbounded at the limits, tame; the
        small secondary step keeps its second-order effect on the ankles under the tolerance,
        so that one iteration per frame usually suffices.
    straight_knee : float
        Knee angle (rad) under which the pose is tested for the singularity (damping).
    inertia_every : int
        Frames between updates of the inertia weighting (it changes slowly over a cycle).
    on_unreachable : {"error", "closest"}
    """

    tolerance: float = 1e-4
    max_iterations: int = 60
    max_iterations_first: int = 300
    null_gain: float = 0.5
    weight_limits: float = 0.02
    weight_energy: float = 0.5
    weight_stance: float = 0.5
    damping_threshold: float = 0.03
    damping_max: float = 0.03
    limit_margin: float = 0.05
    max_task_step: float = 0.05
    max_joint_step: float = 0.2
    max_null_step: float = 0.004
    straight_knee: float = 0.2
    inertia_every: int = 5
    on_unreachable: str = "error"


@dataclass
class IKResult:
    """What the solver found.

    Attributes
    ----------
    angles : (n_frames, 11) float array, radians
        In :data:`gaitexport.skeleton.DOF_NAMES` order.
    error : (n_frames,) float array, metres
        The larger of the two ankles' distances to their targets.
    iterations : (n_frames,) int array
    damping : (n_frames,) float array
        The largest damping ``lambda`` used in the frame (0: none).
    limits_active : (n_frames, 11) bool array
        DOFs within ``limit_margin`` of their range from a limit at the solution.
    converged : (n_frames,) bool array
    settings : IKSettings
    """

    angles: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    damping: np.ndarray
    limits_active: np.ndarray
    converged: np.ndarray
    settings: IKSettings = field(default_factory=IKSettings)

    @property
    def max_error(self) -> float:
        """Largest effector error over the frames, metres."""
        return float(self.error.max())

    def tasks(self) -> dict[str, object]:
        """Which secondary tasks acted, for reports."""
        return {
            "joint_limits": {DOF_NAMES[j]: int(self.limits_active[:, j].sum())
                             for j in range(N_DOF) if self.limits_active[:, j].any()},
            "damped_frames": int((self.damping > 0).sum()),
            "max_damping": float(self.damping.max()),
            "kinetic_energy_weight": self.settings.weight_energy,
            "stance_weight": self.settings.weight_stance,
        }


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (numpy's is slow for a few rows)."""
    return a[:, [1, 2, 0]] * b[:, [2, 0, 1]] - a[:, [2, 0, 1]] * b[:, [1, 2, 0]]


_LEG_ORDER = np.array([7, 3, 8, 4, 9, 5, 10, 6])
# Jacobian layout: rows 0-2 the left ankle, 3-5 the right; (axis index, ankle row) of each entry.
_J_DOFS = np.array([0, 1, 2, 0, 1, 2, 7, 8, 9, 10, 3, 4, 5, 6])
_J_ANKLE = np.array([0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1])


class _Chain:
    """Constants of a skeleton's chain, prepared for fast per-frame kinematics."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        self.axes = np.array([DOF_AXES[name] for name in DOF_NAMES])
        self.skew = np.array([[[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]] for a in self.axes], dtype=float)
        self.skew2 = self.skew @ self.skew
        self._eye9 = np.tile(np.eye(3).ravel(), (N_DOF, 1))
        self._skew9, self._skew2_9 = self.skew.reshape(N_DOF, 9), self.skew2.reshape(N_DOF, 9)
        self._parents = np.empty((N_DOF, 3, 3))
        self._parents[0] = np.eye(3)
        # Legs stacked as [left, right].
        self.hip_offsets = np.array([[0.0, 0.5 * skeleton.hip_spacing, 0.0], [0.0, -0.5 * skeleton.hip_spacing, 0.0]])
        self.femurs = np.array([skeleton.femur_left, skeleton.femur_right])
        self.tibias = np.array([skeleton.tibia_left, skeleton.tibia_right])
        self.lower, self.upper = skeleton.limits[:, 0], skeleton.limits[:, 1]
        self.rest = skeleton.rest_angles()
        self._j_rows = (3 * _J_ANKLE[None, :] + np.arange(3)[:, None]).ravel()
        self._j_cols = np.tile(_J_DOFS, (3, 1)).ravel()
        self._segments = _segment_table(skeleton)

    def rotations(self, q: np.ndarray) -> np.ndarray:
        """(11, 3, 3) rotation of each DOF (Rodrigues' formula on flattened matrices: fast at this size)."""
        flat = self._eye9 + np.sin(q)[:, None] * self._skew9 + (1.0 - np.cos(q))[:, None] * self._skew2_9
        return flat.reshape(N_DOF, 3, 3)

    def pose(self, q: np.ndarray):
        """World joint axes (11, 3), pivots (11, 3), ankles (2, 3), hips, knees (2, 3), thigh and shank axes (2, 3)."""
        r = self.rotations(q)
        legs = r[_LEG_ORDER].reshape(4, 2, 3, 3)  # [flexion, adduction, rotation, knee] x [left, right]
        p01 = r[0] @ r[1]
        pelvis = p01 @ r[2]
        flexed = pelvis @ legs[0]
        abducted = flexed @ legs[1]
        thigh = abducted @ legs[2]
        shank = thigh @ legs[3]
        hips = self.hip_offsets @ pelvis.T
        knees = hips - self.femurs[:, None] * thigh[:, :, 2]
        ankles = knees - self.tibias[:, None] * shank[:, :, 2]
        parents = self._parents
        parents[1], parents[2], parents[3], parents[7] = r[0], p01, pelvis, pelvis
        parents[4:7] = flexed[1], abducted[1], thigh[1]
        parents[8:11] = flexed[0], abducted[0], thigh[0]
        axes = np.einsum("jab,jb->ja", parents, self.axes)
        pivots = np.zeros((N_DOF, 3))
        pivots[3:6], pivots[6] = hips[1], knees[1]
        pivots[7:10], pivots[10] = hips[0], knees[0]
        return axes, pivots, ankles, hips, knees, thigh[:, :, 2], shank[:, :, 2]

    def kinematics(self, q: np.ndarray, with_inertia: bool = False):
        """Ankles (2, 3) [left, right], Jacobian (6, 11), and optionally the inertia (11, 11)."""
        axes, pivots, ankles, hips, knees, thigh_axes, shank_axes = self.pose(q)
        entries = _cross(axes[_J_DOFS], ankles[_J_ANKLE] - pivots[_J_DOFS])
        jacobian = np.zeros((6, N_DOF))
        jacobian[self._j_rows, self._j_cols] = entries.T.ravel()
        if not with_inertia:
            return ankles, jacobian, None
        return ankles, jacobian, self._inertia(axes, pivots, hips, knees, ankles, thigh_axes, shank_axes)

    def _inertia(self, axes, pivots, hips, knees, ankles, thigh_axes, shank_axes) -> np.ndarray:
        """Joint-space inertia of the chain and the upper body it carries (per unit body mass)."""
        table = self._segments
        trunk_axis = axes[2] / np.linalg.norm(axes[2])  # the pelvis's own z: its last DOF's axis
        centres = np.concatenate([
            (table.hat_height * trunk_axis)[None, :],
            hips - table.thigh_com[:, None] * thigh_axes,
            knees - table.shank_com[:, None] * shank_axes,
            ankles,
        ])
        directions = np.concatenate([trunk_axis[None, :], thigh_axes, shank_axes, shank_axes])
        linear = np.zeros((7, N_DOF, 3))
        angular = np.zeros((7, N_DOF, 3))
        segment, dof = table.pairs
        linear[segment, dof] = _cross(axes[dof], centres[segment] - pivots[dof])
        angular[segment, dof] = axes[dof]
        along = directions[:, :, None] * directions[:, None, :]
        tensors = table.masses[:, None, None] * (
            table.transverse[:, None, None] ** 2 * (np.eye(3) - along) + table.axial[:, None, None] ** 2 * along)
        return (np.einsum("k,kia,kja->ij", table.masses, linear, linear)
                + np.einsum("kia,kab,kjb->ij", angular, tensors, angular))


@dataclass(frozen=True)
class _SegmentTable:
    """Inertial parameters of the chain's segments, per unit body mass, in the order
    HAT (on the pelvis), left thigh, right thigh, left shank, right shank, left foot, right foot."""

    masses: np.ndarray
    transverse: np.ndarray
    axial: np.ndarray
    thigh_com: np.ndarray
    shank_com: np.ndarray
    hat_height: float
    pairs: tuple[np.ndarray, np.ndarray]


def _segment_table(skeleton: Skeleton) -> _SegmentTable:
    femurs = np.array([skeleton.femur_left, skeleton.femur_right])
    tibias = np.array([skeleton.tibia_left, skeleton.tibia_right])
    hat_length = HAT_TO_LEG * skeleton.leg_length
    m_hat, com_hat, gyration_hat = WINTER["hat"]
    m_thigh, com_thigh, gyration_thigh = WINTER["thigh"]
    m_shank, com_shank, gyration_shank = WINTER["shank"]
    m_foot = WINTER["foot"][0]
    pelvis, left_hip, right_hip = [0, 1, 2], [0, 1, 2, 7, 8, 9], [0, 1, 2, 3, 4, 5]
    return _SegmentTable(
        masses=np.array([m_hat, m_thigh, m_thigh, m_shank, m_shank, m_foot, m_foot]),
        transverse=np.r_[gyration_hat * hat_length, gyration_thigh * femurs, gyration_shank * tibias, 0.0, 0.0],
        axial=np.r_[gyration_hat * hat_length, _AXIAL_GYRATION * femurs, _AXIAL_GYRATION * tibias, 0.0, 0.0],
        thigh_com=com_thigh * femurs,
        shank_com=com_shank * tibias,
        hat_height=com_hat * hat_length,
        pairs=_pairs([pelvis, left_hip, right_hip, left_hip + [10], right_hip + [6], left_hip + [10], right_hip + [6]]),
    )


def _pairs(dofs_per_segment: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """(segment, DOF) index pairs: which DOFs move each segment."""
    segments = [k for k, dofs in enumerate(dofs_per_segment) for _ in dofs]
    return np.array(segments), np.array([d for dofs in dofs_per_segment for d in dofs])


def _limit_gradient(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    span = upper - lower
    return span**2 * (2.0 * q - upper - lower) / (4.0 * (upper - q) ** 2 * (q - lower) ** 2)


def _weighted_pinv(jacobian: np.ndarray, weight_inverse: np.ndarray, q: np.ndarray,
                   settings: IKSettings) -> tuple[np.ndarray, float]:
    """``W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1`` and the damping ``lambda`` used.

    This chain is singular only when a knee is (nearly) straight: the smallest singular value of
    ``J W^-1/2`` is computed, and damping applied, only then."""
    weighted = jacobian @ weight_inverse
    gram = weighted @ jacobian.T
    damping = 0.0
    if min(abs(q[6]), abs(q[10])) < settings.straight_knee:
        smallest = float(np.sqrt(max(np.linalg.eigvalsh(gram)[0], 0.0)))
        if smallest < settings.damping_threshold:
            damping = settings.damping_max * float(np.sqrt(1.0 - (smallest / settings.damping_threshold) ** 2))
            gram = gram + damping**2 * np.eye(6)
    return weighted.T @ np.linalg.inv(gram), damping


def _bounded(step: np.ndarray, largest: float) -> np.ndarray:
    """The step scaled down so that no DOF moves by more than ``largest`` radians."""
    biggest = float(np.max(np.abs(step)))
    return step if biggest <= largest else step * (largest / biggest)


def _weight_inverse(inertia: np.ndarray, weight: float) -> np.ndarray:
    scale = np.mean(np.diag(inertia))
    return np.linalg.inv((1.0 - weight) * scale * np.eye(N_DOF) + weight * inertia) * scale


@dataclass
class _State:
    """The pose being solved and its kinematics, carried from frame to frame (the warm start)."""

    q: np.ndarray
    ankles: np.ndarray
    jacobian: np.ndarray
    weight_inverse: np.ndarray


def _secondary(chain: _Chain, q: np.ndarray, settings: IKSettings) -> np.ndarray:
    delta = -settings.weight_limits * _limit_gradient(q, chain.lower, chain.upper)
    delta[_STANCE_DOFS] += settings.weight_stance * (chain.rest[_STANCE_DOFS] - q[_STANCE_DOFS])
    return delta


def _solve_frame(chain: _Chain, state: _State, target: np.ndarray, settings: IKSettings, cap: int):
    """Iterate equation (1) from ``state`` until the ankles are within tolerance; returns
    (error, iterations, damping) and leaves the solution and its kinematics in ``state``."""
    margin = 1e-6 * (chain.upper - chain.lower)
    lower, upper = chain.lower + margin, chain.upper - margin
    largest_damping = 0.0
    for iteration in range(cap + 1):
        offset = target - state.ankles
        error = float(np.sqrt(np.max(np.sum(offset * offset, axis=1))))
        if error < settings.tolerance or iteration == cap:
            return error, iteration, largest_damping
        pinv, damping = _weighted_pinv(state.jacobian, state.weight_inverse, state.q, settings)
        largest_damping = max(largest_damping, damping)
        primary = pinv @ (offset.reshape(6) * min(1.0, settings.max_task_step / error))
        delta = _secondary(chain, state.q, settings)
        secondary = settings.null_gain * (delta - pinv @ (state.jacobian @ delta))
        step = _bounded(primary, settings.max_joint_step) + _bounded(secondary, settings.max_null_step)
        state.q = np.clip(state.q + step, lower, upper)
        state.ankles, state.jacobian, _ = chain.kinematics(state.q)
    return error, cap, largest_damping


def _within_reach(chain: _Chain, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Targets beyond a leg's reach from its hip (at pose ``q``) pulled in along the hip-target line
    to 0.999 of the reach: the closest pose then stretches that leg toward its target and keeps
    the other on its own."""
    _, _, _, hips, _, _, _ = chain.pose(q)
    reach = 0.999 * (chain.femurs + chain.tibias)
    offset = target - hips
    distance = np.linalg.norm(offset, axis=1)
    scale = np.minimum(1.0, reach / distance)
    return hips + offset * scale[:, None]


def _retry(chain: _Chain, state: _State, target: np.ndarray, settings: IKSettings, error: np.ndarray,
           iterations: np.ndarray, damping: np.ndarray, frame: int) -> _State:
    """A frame the warm start did not solve: once more from the reference stance; then, near the
    edge of the workspace (where the pelvis must move and its inertia weighting and damping slow
    that down), with the primary task alone and the unweighted pseudo-inverse."""
    attempts = [
        (_State(chain.rest.copy(), *chain.kinematics(chain.rest)[:2], state.weight_inverse), settings),
        (_State(state.q.copy(), state.ankles, state.jacobian, np.eye(N_DOF)),
         replace(settings, weight_stance=0.0, weight_limits=0.0, weight_energy=0.0)),
    ]
    for candidate, attempt_settings in attempts:
        result = _solve_frame(chain, candidate, target, attempt_settings, settings.max_iterations_first)
        iterations[frame] += result[1]
        if result[0] < error[frame]:
            state = candidate
            error[frame], damping[frame] = result[0], result[2]
        if error[frame] < settings.tolerance:
            break
    return state


def _check_reach(chain: _Chain, q: np.ndarray, targets: np.ndarray, frame: int, settings: IKSettings) -> None:
    """Raise when a target lies beyond its leg's reach from the hip (at the pose reached)."""
    if settings.on_unreachable == "closest":
        return
    _, _, _, hips, _, _, _ = chain.pose(q)
    for row, name in ((0, "left"), (1, "right")):
        reach = chain.femurs[row] + chain.tibias[row]
        distance = float(np.linalg.norm(targets[row] - hips[row]))
        if distance > reach * (1.0 + 1e-9):
            raise SolveError(
                "ik", f"frame {frame}", f"the {name} ankle target is {100 * (distance - reach):.2f} cm beyond the "
                f"leg's reach (femur + tibia = {100 * reach:.2f} cm from the hip)",
                "shorten the step or the stance height, or ask for the closest reachable pose")


def solve(skeleton: Skeleton, ankle_left: np.ndarray, ankle_right: np.ndarray,
          settings: IKSettings | None = None, initial: np.ndarray | None = None) -> IKResult:
    """Joint angles that put the ankles on their trajectories.

    Parameters
    ----------
    skeleton : Skeleton
    ankle_left, ankle_right : (n_frames, 3) float arrays, metres
        Targets in the pelvis-centred frame (x forward, y left, z up).
    settings : IKSettings, optional
    initial : (11,) float array, radians, optional
        Starting pose of the first frame (default: the reference stance).

    Returns
    -------
    IKResult

    Raises
    ------
    SolveError
        A target beyond the leg's reach, or frames that do not converge (unless
        ``settings.on_unreachable == "closest"``: then they are returned, flagged).
    """
    settings = settings or IKSettings()
    chain = _Chain(skeleton)
    targets = np.stack([np.asarray(ankle_left, float), np.asarray(ankle_right, float)], axis=1)
    n = len(targets)
    angles = np.empty((n, N_DOF))
    error = np.empty(n)
    iterations = np.empty(n, dtype=int)
    damping = np.empty(n)
    margin = 1e-6 * (chain.upper - chain.lower)
    start = chain.rest if initial is None else np.asarray(initial, float)
    q = np.clip(start, chain.lower + margin, chain.upper - margin)
    ankles, jacobian, inertia = chain.kinematics(q, with_inertia=True)
    state = _State(q, ankles, jacobian, _weight_inverse(inertia, settings.weight_energy))
    for frame in range(n):
        target = targets[frame]
        if settings.on_unreachable == "closest":
            target = _within_reach(chain, state.q, target)
        if frame and frame % settings.inertia_every == 0:
            state.ankles, state.jacobian, inertia = chain.kinematics(state.q, with_inertia=True)
            state.weight_inverse = _weight_inverse(inertia, settings.weight_energy)
        cap = settings.max_iterations_first if frame == 0 else settings.max_iterations
        error[frame], iterations[frame], damping[frame] = _solve_frame(chain, state, target, settings, cap)
        if error[frame] >= settings.tolerance:
            state = _retry(chain, state, target, settings, error, iterations, damping, frame)
        if error[frame] >= settings.tolerance:
            _check_reach(chain, state.q, targets[frame], frame, settings)
        angles[frame] = state.q
        offset = targets[frame] - state.ankles
        error[frame] = float(np.sqrt(np.max(np.sum(offset * offset, axis=1))))
    converged = error < settings.tolerance
    if not converged.all() and settings.on_unreachable != "closest":
        frames = np.flatnonzero(~converged)
        raise SolveError(
            "ik", f"frames {frames[0]}-{frames[-1]}" if len(frames) > 1 else f"frame {frames[0]}",
            f"{len(frames)} frame(s) did not reach {settings.tolerance * 1000:.2f} mm in {settings.max_iterations} "
            f"iterations (largest error {error.max() * 1000:.2f} mm)",
            "lower the kinetic-energy weight or raise the iteration cap, or ask for the closest reachable pose")
    span = chain.upper - chain.lower
    near = np.minimum(angles - chain.lower, chain.upper - angles) < settings.limit_margin * span
    return IKResult(angles, error, iterations, damping, near, converged, settings)
