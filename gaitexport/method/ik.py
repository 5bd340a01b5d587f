"""Inverse kinematics of the 11-DOF chain with biomechanical secondary tasks (paper §3.4).

Per frame, warm-started from the previous frame's solution (the first from the reference stance),
the solver iterates the paper's equation (1)::

    dtheta = J+ dX + alpha (I - J+ J) delta

until both ankles are within ``tolerance`` (0.1 mm) of their targets, or an iteration cap (then
the frame is flagged as not converged). ``J`` is the analytic 6 x 11 Jacobian of the two ankles.
A frame's first step asks for ``dX`` less the second-order part of the ankles' motion that the
Jacobian will not predict, extrapolated from the previous two frames' first steps, where it is
measured: along a gait cycle one step then usually lands within tolerance (1.1 iterations per
frame instead of 1.8). Convergence is always tested on the true error.

Speed (``benchmarks/ik.py``): one pose at a time, the matrices are 3 x 3 to 11 x 11, where numpy's
per-call overhead costs more than the arithmetic. The chain's rotations, joint centres and
Jacobian are therefore computed in plain floats; numpy does the matrix products, the inertia
and the small symmetric systems (``numpy.linalg``: no scipy on the main command's path).
Several walks of one skeleton (a sweep's chunk of hypotheses) are solved together by
:func:`solve_many`: frame by frame, the same iterations with the walks as the rows of arrays (the
same arithmetic: the same angles, bit for bit on the Lucy grid), 5 times cheaper per walk in
batches of 64.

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

import math
import reprlib
from dataclasses import dataclass, field, fields, replace
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError, SolveError
from ..model.chain import DOF_AXES, DOF_NAMES, N_DOF, Skeleton
from ..units import MM, m_to_cm
from .retarget import REACH_FRACTION

__all__ = ["IKSettings", "IKResult", "solve", "solve_many", "WINTER", "SETTING_BOUNDS", "UNREACHABLE_CHOICES", "LIMIT_INSIDE",
           "REACH_SLACK"]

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
LIMIT_INSIDE = 1e-6
"""Fraction of each DOF's range by which the solver's steps stay inside its limits (the limit
task's gradient is infinite at the limits themselves)."""
REACH_SLACK = 1e-9
"""Relative slack of the reach test: a target farther from the hip than the leg's length by less
than this fraction of it (rounding) counts as reachable."""

_SIDES = ("left", "right")
_PELVIS_CHAIN = ("pelvis_tilt", "pelvis_list", "pelvis_rotation")
"""The pelvis's DOFs, from the world inward: each turns from the frame of the one before it."""


def _leg_chain(side: str) -> tuple[str, ...]:
    """The DOFs of one leg ("left", "right"), from the pelvis outward: the hip's three, the knee."""
    s = side[0]
    return (f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}", f"knee_angle_{s}")


def _dofs(names: tuple[str, ...]) -> tuple[int, ...]:
    """The column indices of DOFs named in :data:`gaitexport.model.chain.DOF_NAMES`."""
    return tuple(DOF_NAMES.index(name) for name in names)


_PELVIS = _dofs(_PELVIS_CHAIN)
_LEGS = {side: _dofs(_leg_chain(side)) for side in _SIDES}
"""Per side, the DOFs (hip flexion, adduction, rotation, knee) from the pelvis outward."""
_HIPS = {side: dofs[:-1] for side, dofs in _LEGS.items()}
_KNEES = {side: dofs[-1] for side, dofs in _LEGS.items()}
_THIGHS = {side: dofs[-2] for side, dofs in _LEGS.items()}
"""Per side, the DOF whose frame is the thigh's (the hip's last rotation)."""
_STANCE_DOFS = np.array(_PELVIS + _HIPS["left"] + _HIPS["right"])
"""The DOFs the reference-stance task pulls toward their rest angles: the pelvis's and the hips'."""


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

    def to_record(self) -> dict[str, Any]:
        """The settings as the record's ``solver`` section: field name to value, SI units."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_record(cls, record: Any, source: str = "-") -> IKSettings:
        """Settings from a record's ``solver`` section, every field given and within
        :data:`SETTING_BOUNDS` (the bounds of ``schemas/hypothesis.schema.json``).

        Parameters
        ----------
        record : dict
            Field name to value, as :meth:`to_record` writes it.
        source : str
            The file the section came from, for errors.

        Raises
        ------
        InputError
            Not a mapping, an unknown or missing field, or a value of the wrong type or out of
            its bounds (the error names the field).
        """
        if not isinstance(record, dict):
            raise InputError(source, "/solver", f"is a {type(record).__name__}, not an object",
                             "give the solver settings as an object of named values")
        known = [f.name for f in fields(cls)]
        for name in record:
            if name not in known:
                raise InputError(source, f"/solver/{name}", "is not a solver setting",
                                 f"give only {', '.join(known)}")
        for f in fields(cls):
            if f.name not in record:
                raise InputError(source, f"/solver/{f.name}", "is missing", "give every solver setting")
            _check_setting(f.name, f.type, record[f.name], source)
        return cls(**record)


SETTING_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "tolerance": (1e-9, 0.01, False),
    "max_iterations": (1, 1000, False),
    "max_iterations_first": (1, 10000, False),
    "null_gain": (0, 10, False),
    "weight_limits": (0, 1000, False),
    "weight_energy": (0, 1, False),
    "weight_stance": (0, 1000, False),
    "damping_threshold": (0, 1, False),
    "damping_max": (0, 1, False),
    "limit_margin": (0, 0.5, False),
    "max_task_step": (0, 1, True),
    "max_joint_step": (0, 3.15, True),
    "max_null_step": (0, 1, True),
    "straight_knee": (0, 3.15, False),
    "inertia_every": (1, 1000, False),
}
"""(lowest, highest, whether the lowest is excluded) of each numeric :class:`IKSettings` field
that a record may hold: those of the ``solver`` section of ``schemas/hypothesis.schema.json``."""
UNREACHABLE_CHOICES = ("error", "closest")
"""The values of :attr:`IKSettings.on_unreachable`."""


def _shown(value: Any) -> str:
    """A value for an error message, of bounded length (an integer past 64 bits by its size)."""
    if isinstance(value, int) and abs(value).bit_length() > 64:
        return f"an integer of {abs(value).bit_length()} bits"
    return reprlib.repr(value)


def _check_setting(name: str, kind: str, value: Any, source: str) -> None:
    """Raise InputError naming ``/solver/<name>`` when ``value`` is not of the field's type
    (``kind``: "int", "float" or "str", as annotated) or out of its bounds."""
    if kind == "str":
        if value not in UNREACHABLE_CHOICES:
            raise InputError(source, f"/solver/{name}",
                             f"{_shown(value)} is not one of {', '.join(UNREACHABLE_CHOICES)}",
                             f"give {' or '.join(UNREACHABLE_CHOICES)}")
        return
    integer = kind == "int"
    types = (int,) if integer else (int, float)
    finite = not isinstance(value, float) or math.isfinite(value)
    if isinstance(value, bool) or not isinstance(value, types) or not finite:
        raise InputError(source, f"/solver/{name}", f"{_shown(value)} is not {'an integer' if integer else 'a number'}",
                         f"give a finite {'integer' if integer else 'number'}")
    lowest, highest, excluded = SETTING_BOUNDS[name]
    if value < lowest or (excluded and value == lowest) or value > highest:
        raise InputError(source, f"/solver/{name}", f"{_shown(value)} is outside {'(' if excluded else '['}{lowest:g}, "
                         f"{highest:g}]", "give a value within those bounds")


@dataclass
class IKResult:
    """What the solver found.

    Attributes
    ----------
    angles : (n_frames, 11) float array, radians
        In :data:`gaitexport.model.chain.DOF_NAMES` order.
    error : (n_frames,) float array, metres
        The larger of the two ankles' distances to their targets.
    iterations : (n_frames,) int array
    damping : (n_frames,) float array
        The largest damping ``lambda`` used in the frame (0: none).
    limits_active : (n_frames, 11) bool array
        DOFs within ``limit_margin`` of their range from a limit at the solution.
    converged : (n_frames,) bool array
    settings : IKSettings
    inertia : (n_frames, 11, 11) float array, m^2 per unit body mass
        The joint-space inertia the solver weighted each frame by (updated every
        ``settings.inertia_every`` frames): with the joint rates, the chain's kinetic energy.
    """

    angles: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    damping: np.ndarray
    limits_active: np.ndarray
    converged: np.ndarray
    settings: IKSettings = field(default_factory=IKSettings)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((0, N_DOF, N_DOF)))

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


_CENTRES = ("pelvis", "hip_left", "knee_left", "ankle_left", "hip_right", "knee_right", "ankle_right")
"""The joint centres, in the order :meth:`_Chain.pose` computes them."""


def _links() -> tuple[tuple[int, int], ...]:
    """(DOF, the DOF whose frame it turns from, -1 for the world) from the pelvis outward: every
    DOF after its parent, whatever their order in :data:`DOF_NAMES`."""
    chains = [_PELVIS, _PELVIS[-1:] + _LEGS["left"], _PELVIS[-1:] + _LEGS["right"]]
    links = [(_PELVIS[0], -1)] + [(dof, parent) for chain in chains for parent, dof in zip(chain, chain[1:])]
    return tuple(links)


def _pivots() -> tuple[int, ...]:
    """The joint centre (index into :data:`_CENTRES`) each DOF's axis passes through, in
    :data:`DOF_NAMES` order: the pelvis centre for the pelvis, the hip for the hip, the knee for the knee."""
    pivot = dict.fromkeys(_PELVIS, _CENTRES.index("pelvis"))
    for side in _SIDES:
        pivot.update(dict.fromkeys(_HIPS[side], _CENTRES.index(f"hip_{side}")))
        pivot[_KNEES[side]] = _CENTRES.index(f"knee_{side}")
    return tuple(pivot[j] for j in range(N_DOF))


_LINKS = _links()
_PIVOT = _pivots()
_ANKLES = tuple(_CENTRES.index(f"ankle_{side}") for side in _SIDES)
_MOVES = tuple((3 * row, _ANKLES[row], _PELVIS + _LEGS[side]) for row, side in enumerate(_SIDES))
"""(first Jacobian row, ankle centre, the DOFs that move it) of the left, then the right ankle."""
_LONG_AXES = (_THIGHS["left"], _THIGHS["right"], _KNEES["left"], _KNEES["right"])
"""The DOFs whose frames' z axes are the left and right thighs', then the shanks' (knee to hip, ankle to knee)."""
_HIP_CENTRES = tuple(_CENTRES.index(f"hip_{side}") for side in _SIDES)
_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])  # (a x b)_i = a_next b_after - a_after b_next


def _turn(frame: tuple, axis: int, angle: float) -> tuple:
    """``frame @ R(e_axis, angle)`` for a rotation stored as a row-major 9-tuple.

    At this size (3 x 3, one pose at a time) plain floats beat numpy's per-call overhead several
    times over, and a turn about a coordinate axis mixes only two columns."""
    c, s = math.cos(angle), math.sin(angle)
    m0, m1, m2, m3, m4, m5, m6, m7, m8 = frame
    if axis == 0:
        return (m0, c * m1 + s * m2, c * m2 - s * m1, m3, c * m4 + s * m5, c * m5 - s * m4,
                m6, c * m7 + s * m8, c * m8 - s * m7)
    if axis == 1:
        return (c * m0 - s * m2, m1, s * m0 + c * m2, c * m3 - s * m5, m4, s * m3 + c * m5,
                c * m6 - s * m8, m7, s * m6 + c * m8)
    return (c * m0 + s * m1, c * m1 - s * m0, m2, c * m3 + s * m4, c * m4 - s * m3, m5,
            c * m6 + s * m7, c * m7 - s * m6, m8)


class _Pose(NamedTuple):
    """The chain at one pose, in plain floats: each DOF's frame (row-major 9-tuples), its world
    axis (3-tuples, unit), and the joint centres (3-tuples, metres) in :data:`_CENTRES` order."""

    frames: list
    axes: list
    centres: list


class _Chain:
    """Constants of a skeleton's chain, prepared for fast per-frame kinematics."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        axes = np.array([DOF_AXES[name] for name in DOF_NAMES])
        self._axis = tuple(int(np.flatnonzero(axis)[0]) for axis in axes)  # DOF_AXES: signed unit axes
        self._sign = tuple(float(axis[k]) for axis, k in zip(axes, self._axis))
        half = 0.5 * skeleton.hip_spacing
        # (thigh DOF, knee DOF, hip offset on the pelvis's y, femur, tibia) of the left, then the right leg
        self._legs = ((_THIGHS["left"], _KNEES["left"], half, skeleton.femur_left, skeleton.tibia_left),
                      (_THIGHS["right"], _KNEES["right"], -half, skeleton.femur_right, skeleton.tibia_right))
        self.signs = np.array(self._sign)
        self.hip_offsets = np.array([half, -half])
        self.femurs = np.array([skeleton.femur_left, skeleton.femur_right])
        self.tibias = np.array([skeleton.tibia_left, skeleton.tibia_right])
        self.lower, self.upper = skeleton.limits[:, 0], skeleton.limits[:, 1]
        self.rest = skeleton.rest_angles()
        self.quarter_span_squared, self.limit_sum = 0.25 * (self.upper - self.lower) ** 2, self.upper + self.lower
        margin = LIMIT_INSIDE * (self.upper - self.lower)
        self.inside_lower, self.inside_upper = self.lower + margin, self.upper - margin  # steps are clipped to these
        self.stance_mask = np.isin(np.arange(N_DOF), _STANCE_DOFS).astype(float)
        self._segments = _segment_table(skeleton)

    def pose(self, q: np.ndarray) -> _Pose:
        """The chain at the angles ``q`` (11,), radians."""
        angles = q.tolist()
        frames, axes = [_IDENTITY] * N_DOF, [(0.0, 0.0, 0.0)] * N_DOF
        for j, parent_dof in _LINKS:
            parent = _IDENTITY if parent_dof < 0 else frames[parent_dof]
            k, sign = self._axis[j], self._sign[j]
            frames[j] = _turn(parent, k, sign * angles[j])
            axes[j] = (sign * parent[k], sign * parent[3 + k], sign * parent[6 + k])
        centres = [(0.0, 0.0, 0.0)]
        pelvis = frames[_PELVIS[-1]]
        for thigh, shank, offset, femur, tibia in self._legs:
            t, s = frames[thigh], frames[shank]
            hip = (offset * pelvis[1], offset * pelvis[4], offset * pelvis[7])
            knee = (hip[0] - femur * t[2], hip[1] - femur * t[5], hip[2] - femur * t[8])
            centres += [hip, knee, (knee[0] - tibia * s[2], knee[1] - tibia * s[5], knee[2] - tibia * s[8])]
        return _Pose(frames, axes, centres)

    @staticmethod
    def hips(pose: _Pose) -> np.ndarray:
        """The hips (2, 3) [left, right], metres."""
        return np.array([pose.centres[_HIP_CENTRES[0]], pose.centres[_HIP_CENTRES[1]]])

    @staticmethod
    def kinematics(pose: _Pose) -> tuple[np.ndarray, np.ndarray]:
        """Ankles (6,) [left x y z, right x y z], metres, and their analytic Jacobian (6, 11), metres
        per radian.

        Column ``j`` of the Jacobian, for each ankle that DOF ``j`` moves, is the cross product of
        its world axis with the lever from its pivot to the ankle. The 14 products are computed in
        plain floats: vectorized with numpy (the axes and levers selected by one product, crossed
        by one contraction with the Levi-Civita symbol) they cost 25 µs more per call, which
        takes the 100-frame benchmark from 17 to 20 ms."""
        centres, axes = pose.centres, pose.axes
        rows = [[0.0] * N_DOF for _ in range(6)]
        for first_row, ankle, dofs in _MOVES:
            ax, ay, az = centres[ankle]
            for j in dofs:
                px, py, pz = centres[_PIVOT[j]]
                lx, ly, lz = ax - px, ay - py, az - pz
                ux, uy, uz = axes[j]
                rows[first_row][j] = uy * lz - uz * ly
                rows[first_row + 1][j] = uz * lx - ux * lz
                rows[first_row + 2][j] = ux * ly - uy * lx
        return np.array(centres[_ANKLES[0]] + centres[_ANKLES[1]]), np.array(rows)

    def inertia(self, pose: _Pose) -> np.ndarray:
        """Joint-space inertia (11, 11) of the chain and the upper body it carries, per unit body
        mass (m^2): ``sum_k m_k Jv_k^T Jv_k + Jw_k^T I_k Jw_k`` over the segments ``k``."""
        table = self._segments
        vectors = np.array(pose.axes + pose.centres + [pose.frames[j][2::3] for j in _LONG_AXES])
        axes, centres = vectors[:N_DOF], vectors[N_DOF:N_DOF + len(_CENTRES)]
        directions = vectors[table.direction_rows]
        masses_centres = centres[table.proximal] - table.proximal_to_centre * directions
        segment, dof = table.pairs
        pair_axes = axes[dof]
        lever = masses_centres[segment] - centres[table.pair_pivots]
        # One row per DOF, three columns per segment: the velocity of the segment's centre of mass
        # and its angular velocity per unit DOF rate, times the square roots of m and m r_t^2; and
        # one column per segment: the angular velocity along the segment's axis.
        linear, angular = np.zeros((2, N_DOF, 3 * len(table.isotropic)))
        linear.flat[table.pair_cells] = (table.root_masses * (
            pair_axes[:, _NEXT] * lever[:, _AFTER] - pair_axes[:, _AFTER] * lever[:, _NEXT])).ravel()
        angular.flat[table.pair_cells] = (table.root_isotropic * pair_axes).ravel()
        along = np.zeros((N_DOF, len(table.isotropic)))
        along.flat[table.pair_segment_cells] = np.einsum("pa,pa->p", pair_axes, directions[segment])
        return linear @ linear.T + angular @ angular.T + (along * table.anisotropic) @ along.T


@dataclass(frozen=True)
class _SegmentTable:
    """Inertial parameters of the chain's segments, per unit body mass, in the order
    HAT (on the pelvis), left thigh, right thigh, left shank, right shank, left foot, right foot.

    A segment's inertia tensor about its centre of mass, of unit axis ``d``, is
    ``m (r_t^2 (I - d d^T) + r_a^2 d d^T) = isotropic I + anisotropic d d^T`` (transverse and
    axial radii of gyration ``r_t``, ``r_a``)."""

    isotropic: np.ndarray  # (7,) m r_t^2, m^2
    anisotropic: np.ndarray  # (7,) m (r_a^2 - r_t^2), m^2
    proximal: np.ndarray  # (7,) the joint centre (index into _CENTRES) each segment hangs from
    proximal_to_centre: np.ndarray  # (7, 1) from it to the centre of mass, down the segment's axis, m
    direction_rows: np.ndarray  # (7,) the row of the segment's long axis among the inertia's vectors
    pairs: tuple[np.ndarray, np.ndarray]  # (segment, DOF) index pairs: which DOFs move each segment
    pair_pivots: np.ndarray  # the joint centre each pair's DOF turns about
    pair_cells: np.ndarray  # (pairs x 3,) flat cells (DOF row, segment's 3 columns) of each pair
    root_masses: np.ndarray  # (pairs, 1) square root of each pair's segment mass fraction
    root_isotropic: np.ndarray  # (pairs, 1) square root of each pair's segment m r_t^2
    pair_segment_cells: np.ndarray  # (pairs,) flat cells (DOF row, segment column) of each pair


def _segment_table(skeleton: Skeleton) -> _SegmentTable:
    femurs = np.array([skeleton.femur_left, skeleton.femur_right])
    tibias = np.array([skeleton.tibia_left, skeleton.tibia_right])
    hat_length = HAT_TO_LEG * skeleton.leg_length
    m_hat, com_hat, gyration_hat = WINTER["hat"]
    m_thigh, com_thigh, gyration_thigh = WINTER["thigh"]
    m_shank, com_shank, gyration_shank = WINTER["shank"]
    m_foot = WINTER["foot"][0]
    pelvis = list(_PELVIS)
    left_hip, right_hip = pelvis + list(_HIPS["left"]), pelvis + list(_HIPS["right"])
    left_knee, right_knee = [_KNEES["left"]], [_KNEES["right"]]
    masses = np.array([m_hat, m_thigh, m_thigh, m_shank, m_shank, m_foot, m_foot])
    transverse = np.r_[gyration_hat * hat_length, gyration_thigh * femurs, gyration_shank * tibias, 0.0, 0.0]
    axial = np.r_[gyration_hat * hat_length, _AXIAL_GYRATION * femurs, _AXIAL_GYRATION * tibias, 0.0, 0.0]
    segment, dof = _pairs([pelvis, left_hip, right_hip, left_hip + left_knee, right_hip + right_knee,
                           left_hip + left_knee, right_hip + right_knee])
    return _SegmentTable(
        isotropic=masses * transverse**2,
        anisotropic=masses * (axial**2 - transverse**2),
        proximal=np.array([_CENTRES.index(name) for name in (
            "pelvis", "hip_left", "hip_right", "knee_left", "knee_right", "ankle_left", "ankle_right")]),
        # the HAT's centre of mass is above the pelvis centre, up its axis; the feet's at the ankles
        proximal_to_centre=np.r_[-com_hat * hat_length, com_thigh * femurs, com_shank * tibias, 0.0, 0.0][:, None],
        direction_rows=_direction_rows(),
        pairs=(segment, dof),
        pair_pivots=np.array(_PIVOT)[dof],
        pair_cells=((dof * len(masses) + segment)[:, None] * 3 + np.arange(3)).ravel(),
        root_masses=np.sqrt(masses)[segment][:, None],
        root_isotropic=np.sqrt(masses * transverse**2)[segment][:, None],
        pair_segment_cells=dof * len(masses) + segment,
    )


def _direction_rows() -> np.ndarray:
    """The row of each segment's long axis among the vectors :meth:`_Chain.inertia` stacks (the
    DOFs' axes, the joint centres, the frames' z axes of :data:`_LONG_AXES`): the pelvis's z
    (the axis of its last DOF) for the HAT, then the thighs', the shanks', the shanks' for the feet."""
    long_axes = N_DOF + len(_CENTRES)  # the first row of _LONG_AXES: left thigh, right thigh, left shank, right shank
    thighs, shanks = [long_axes, long_axes + 1], [long_axes + 2, long_axes + 3]
    return np.array([_PELVIS[-1], *thighs, *shanks, *shanks])


def _pairs(dofs_per_segment: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """(segment, DOF) index pairs: which DOFs move each segment."""
    segments = [k for k, dofs in enumerate(dofs_per_segment) for _ in dofs]
    return np.array(segments), np.array([d for dofs in dofs_per_segment for d in dofs])


def _limit_gradient(chain: _Chain, q: np.ndarray) -> np.ndarray:
    """Gradient of ``sum((max - min)^2 / (4 (max - q)(q - min)))``, (11,) per radian, at ``q`` kept
    within the limits' inner margins (it is infinite at the limits themselves)."""
    q = np.minimum(np.maximum(q, chain.inside_lower), chain.inside_upper)
    return chain.quarter_span_squared * (2.0 * q - chain.limit_sum) / ((chain.upper - q) * (q - chain.lower)) ** 2


def _weighted_pinv_solve(jacobian: np.ndarray, weight_inverse: np.ndarray, q: np.ndarray,
                         settings: IKSettings, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    """``W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1 rhs`` (``rhs``: (6, k)) and the damping ``lambda`` used.

    This chain is singular only when a knee is (nearly) straight: the smallest singular value of
    ``J W^-1/2`` is computed, and damping applied, only then. A singular, undamped system (a knee
    exactly straight with the test skipped) falls back on the pseudo-inverse."""
    weighted = jacobian @ weight_inverse
    gram = weighted @ jacobian.T
    damping = 0.0
    if min(abs(q[_KNEES["right"]]), abs(q[_KNEES["left"]])) < settings.straight_knee:
        smallest = math.sqrt(max(float(np.linalg.eigvalsh(gram)[0]), 0.0))
        if smallest < settings.damping_threshold:
            damping = settings.damping_max * float(np.sqrt(1.0 - (smallest / settings.damping_threshold) ** 2))
            gram = gram + damping**2 * np.eye(6)
    try:
        solution = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        solution = np.linalg.pinv(gram) @ rhs
    return weighted.T @ solution, damping


def _bounded(step: np.ndarray, largest: float) -> np.ndarray:
    """The step scaled down so that no DOF moves by more than ``largest`` radians."""
    biggest = max(map(abs, step.tolist()))
    return step if biggest <= largest else step * (largest / biggest)


def _larger_norm(offset: np.ndarray) -> float:
    """The larger of the two ankles' distances in a (6,) [left xyz, right xyz] offset, metres."""
    x0, y0, z0, x1, y1, z1 = offset.tolist()
    return math.sqrt(max(x0 * x0 + y0 * y0 + z0 * z0, x1 * x1 + y1 * y1 + z1 * z1))


def _weight_inverse(inertia: np.ndarray, weight: float) -> np.ndarray:
    """``W^-1`` for ``W = ((1 - w) s I + w M) / s``, ``s`` the mean of ``diag M`` (SPD)."""
    scale = float(np.trace(inertia)) / N_DOF
    return np.linalg.inv((1.0 - weight) * np.eye(N_DOF) + (weight / scale) * inertia)


@dataclass
class _State:
    """The pose being solved and its kinematics, carried from frame to frame (the warm start).

    ``bend`` is the part of the ankles' displacement in the last frame's first step that the
    Jacobian did not predict (its second-order part, (6,) metres); ``expected_bend``, the next
    frame's, extrapolated linearly from the last two frames'."""

    q: np.ndarray
    pose: _Pose
    ankles: np.ndarray
    jacobian: np.ndarray
    weight_inverse: np.ndarray
    bend: np.ndarray = field(default_factory=lambda: np.zeros(6))
    expected_bend: np.ndarray = field(default_factory=lambda: np.zeros(6))

    @classmethod
    def at(cls, chain: _Chain, q: np.ndarray, weight_inverse: np.ndarray) -> _State:
        pose = chain.pose(q)
        return cls(q, pose, *chain.kinematics(pose), weight_inverse)

    def learn_bend(self, bend: np.ndarray) -> None:
        self.bend, self.expected_bend = bend, 2.0 * bend - self.bend

    def forget_bend(self) -> None:
        self.bend, self.expected_bend = np.zeros(6), np.zeros(6)


def _secondary(chain: _Chain, q: np.ndarray, settings: IKSettings) -> np.ndarray:
    """``delta`` of equation (1): the weighted sum of the secondary tasks' descent directions, (11,)."""
    delta = -settings.weight_limits * _limit_gradient(chain, q)
    return delta + settings.weight_stance * chain.stance_mask * (chain.rest - q)


def _solve_frame(chain: _Chain, state: _State, target: np.ndarray, settings: IKSettings, cap: int):
    """Iterate equation (1) from ``state`` toward ``target`` ((6,) metres, [left, right]) until the
    ankles are within tolerance; returns (error, iterations, damping) and leaves the solution and
    its kinematics in ``state``.

    The first step asks for the offset less the second-order part expected of it (extrapolated
    from the previous frames' first steps): along a smooth trajectory one step then usually
    lands within tolerance. The test of convergence is always on the true error."""
    largest_damping = 0.0
    for iteration in range(cap + 1):
        offset = target - state.ankles
        error = _larger_norm(offset)
        if error < settings.tolerance or iteration == cap:
            return error, iteration, largest_damping
        asked, size = offset, error
        if iteration == 0 and _larger_norm(state.expected_bend) < 0.5 * error:
            asked = offset - state.expected_bend
            size = _larger_norm(asked)
        delta = _secondary(chain, state.q, settings)
        rhs = np.array([asked * min(1.0, settings.max_task_step / size), state.jacobian @ delta]).T
        moves, damping = _weighted_pinv_solve(state.jacobian, state.weight_inverse, state.q, settings, rhs)
        largest_damping = max(largest_damping, damping)
        secondary = settings.null_gain * (delta - moves[:, 1])
        step = _bounded(moves[:, 0], settings.max_joint_step) + _bounded(secondary, settings.max_null_step)
        q = np.minimum(np.maximum(state.q + step, chain.inside_lower), chain.inside_upper)
        pose = chain.pose(q)
        ankles, jacobian = chain.kinematics(pose)
        if iteration == 0:
            state.learn_bend(ankles - state.ankles - state.jacobian @ (q - state.q))
        state.q, state.pose, state.ankles, state.jacobian = q, pose, ankles, jacobian
    return error, cap, largest_damping


def _within_reach(chain: _Chain, pose: _Pose, target: np.ndarray) -> np.ndarray:
    """Targets ((2, 3) metres, [left, right]) beyond a leg's reach from its hip (at ``pose``)
    pulled in along the hip-target line to :data:`gaitexport.method.retarget.REACH_FRACTION` of the
    reach: the closest pose then stretches that leg toward its target and keeps the other on its own."""
    hips = chain.hips(pose)
    reach = REACH_FRACTION * (chain.femurs + chain.tibias)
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
        (_State.at(chain, chain.rest.copy(), state.weight_inverse), settings),
        (_State(state.q.copy(), state.pose, state.ankles, state.jacobian, np.eye(N_DOF)),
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


def _check_reach(chain: _Chain, pose: _Pose, targets: np.ndarray, frame: int, settings: IKSettings) -> None:
    """Raise when a target lies beyond its leg's reach from the hip (at the pose reached)."""
    if settings.on_unreachable == "closest":
        return
    hips = chain.hips(pose)
    for row, name in ((0, "left"), (1, "right")):
        reach = chain.femurs[row] + chain.tibias[row]
        distance = float(np.linalg.norm(targets[row] - hips[row]))
        if distance > reach * (1.0 + REACH_SLACK):
            raise SolveError(
                "ik", f"frame {frame}", f"the {name} ankle target is {m_to_cm(distance - reach):.2f} cm beyond the "
                f"leg's reach (femur + tibia = {m_to_cm(reach):.2f} cm from the hip)",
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
    targets = np.concatenate([np.asarray(ankle_left, float), np.asarray(ankle_right, float)], axis=1)  # (n, 6)
    n = len(targets)
    angles = np.empty((n, N_DOF))
    error = np.empty(n)
    iterations = np.empty(n, dtype=int)
    damping = np.empty(n)
    start = chain.rest if initial is None else np.asarray(initial, float)
    q = np.clip(start, chain.inside_lower, chain.inside_upper)
    state = _State.at(chain, q, np.eye(N_DOF))
    inertia = np.empty((n, N_DOF, N_DOF))
    inertia[0] = chain.inertia(state.pose)
    state.weight_inverse = _weight_inverse(inertia[0], settings.weight_energy)
    for frame in range(n):
        target = targets[frame]
        if settings.on_unreachable == "closest":
            target = _within_reach(chain, state.pose, target.reshape(2, 3)).ravel()
        if frame and frame % settings.inertia_every == 0:
            inertia[frame] = chain.inertia(state.pose)
            state.weight_inverse = _weight_inverse(inertia[frame], settings.weight_energy)
        elif frame:
            inertia[frame] = inertia[frame - 1]
        cap = settings.max_iterations_first if frame == 0 else settings.max_iterations
        error[frame], iterations[frame], damping[frame] = _solve_frame(chain, state, target, settings, cap)
        if frame == 0:  # its first step came from the reference stance: nothing to extrapolate from
            state.forget_bend()
        if error[frame] >= settings.tolerance:
            state = _retry(chain, state, target, settings, error, iterations, damping, frame)
        if error[frame] >= settings.tolerance:
            _check_reach(chain, state.pose, targets[frame].reshape(2, 3), frame, settings)
        angles[frame] = state.q
        if settings.on_unreachable == "closest":  # solved for a target pulled within reach: the true error
            error[frame] = _larger_norm(targets[frame] - state.ankles)
    return _result(chain, angles, error, iterations, damping, inertia, settings)


def _result(chain: _Chain, angles: np.ndarray, error: np.ndarray, iterations: np.ndarray, damping: np.ndarray,
            inertia: np.ndarray, settings: IKSettings) -> IKResult:
    """The solver's result from its per-frame arrays, the limits it came near flagged.

    Raises
    ------
    SolveError
        Frames that did not converge (unless ``settings.on_unreachable == "closest"``).
    """
    converged = error < settings.tolerance
    if not converged.all() and settings.on_unreachable != "closest":
        frames = np.flatnonzero(~converged)
        raise SolveError(
            "ik", f"frames {frames[0]}-{frames[-1]}" if len(frames) > 1 else f"frame {frames[0]}",
            f"{len(frames)} frame(s) did not reach {settings.tolerance / MM:.2f} mm in {settings.max_iterations} "
            f"iterations (largest error {error.max() / MM:.2f} mm)",
            "lower the kinetic-energy weight or raise the iteration cap, or ask for the closest reachable pose")
    span = chain.upper - chain.lower
    near = np.minimum(angles - chain.lower, chain.upper - angles) < settings.limit_margin * span
    return IKResult(angles, error, iterations, damping, near, converged, settings, inertia)


_MIXED = ((1, 2), (2, 0), (0, 1))
"""Per coordinate axis, the two columns a turn about it mixes (as :func:`_turn` does)."""
_LEG_DOFS = np.array([_LEGS["left"], _LEGS["right"]])
"""(2, 4) the legs' DOFs, left then right, from the pelvis outward (the two turn about the same axes)."""
_ANKLE_DOFS = np.array([_PELVIS + _LEGS[side] for side in _SIDES])
"""(2, 7) the DOFs that move each ankle, left then right."""
_ANKLE_PIVOTS = np.array(_PIVOT)[_ANKLE_DOFS]
_JACOBIAN_ROWS = 3 * np.arange(2)[:, None, None] + np.arange(3)[None, :, None] + np.zeros((1, 1, 7), dtype=int)
_JACOBIAN_COLUMNS = np.broadcast_to(_ANKLE_DOFS[:, None, :], (2, 3, 7))
"""(2, 3, 7) the Jacobian's cells of each ankle's (x, y, z) rows and the DOFs that move it."""
_PER_POSE = ("ankles", "jacobian", "hips", "frames", "axes", "centres")


class _Poses(NamedTuple):
    """Several poses of the chain at once, one row each: the ankles (k, 6) [left, right], their
    Jacobians (k, 6, 11), the hips (k, 2, 3) [left, right], and what the inertia needs: each DOF's
    frame (k, 11, 3, 3), world axis (k, 11, 3), and the joint centres (k, 7, 3)."""

    ankles: np.ndarray
    jacobian: np.ndarray
    hips: np.ndarray
    frames: np.ndarray
    axes: np.ndarray
    centres: np.ndarray


def _turned(parent: np.ndarray, axis: int, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """:func:`_turn` of (..., 3, 3) frames by angles of (..., 1) cosines and sines."""
    a, b = _MIXED[axis]
    frame = parent.copy()
    frame[..., a] = cos * parent[..., a] + sin * parent[..., b]
    frame[..., b] = cos * parent[..., b] - sin * parent[..., a]
    return frame


def _poses(chain: _Chain, q: np.ndarray) -> _Poses:
    """:meth:`_Chain.pose` and :meth:`_Chain.kinematics` of (k, 11) angles: the same arithmetic on
    arrays of poses, the two legs side by side."""
    k = len(q)
    angles = q * chain.signs
    cos, sin = np.cos(angles), np.sin(angles)
    frames, axes = np.empty((k, N_DOF, 3, 3)), np.empty((k, N_DOF, 3))
    parent = np.broadcast_to(np.eye(3), (k, 3, 3))
    for j in _PELVIS:
        axis = chain._axis[j]
        axes[:, j] = chain._sign[j] * parent[:, :, axis]
        parent = frames[:, j] = _turned(parent, axis, cos[:, j, None], sin[:, j, None])
    pelvis = parent
    parent = np.broadcast_to(pelvis[:, None], (k, 2, 3, 3))
    for level in range(_LEG_DOFS.shape[1]):
        dofs = _LEG_DOFS[:, level]
        axis = chain._axis[dofs[0]]
        axes[:, dofs] = chain.signs[dofs][None, :, None] * parent[..., axis]
        parent = frames[:, dofs] = _turned(parent, axis, cos[:, dofs, None], sin[:, dofs, None])
    hips = chain.hip_offsets[None, :, None] * pelvis[:, None, :, 1]
    knees = hips - chain.femurs[None, :, None] * frames[:, _LEG_DOFS[:, -2]][..., 2]
    ankles = knees - chain.tibias[None, :, None] * frames[:, _LEG_DOFS[:, -1]][..., 2]
    centres = np.zeros((k, len(_CENTRES), 3))
    centres[:, 1:4], centres[:, 4:7] = np.stack([hips[:, 0], knees[:, 0], ankles[:, 0]], axis=1), \
        np.stack([hips[:, 1], knees[:, 1], ankles[:, 1]], axis=1)
    u = axes[:, _ANKLE_DOFS]  # (k, 2, 7, 3)
    lever = ankles[:, :, None, :] - centres[:, _ANKLE_PIVOTS]
    cross = np.stack([u[..., 1] * lever[..., 2] - u[..., 2] * lever[..., 1],
                      u[..., 2] * lever[..., 0] - u[..., 0] * lever[..., 2],
                      u[..., 0] * lever[..., 1] - u[..., 1] * lever[..., 0]], axis=2)  # (k, 2, 3, 7)
    jacobian = np.zeros((k, 6, N_DOF))
    jacobian[:, _JACOBIAN_ROWS, _JACOBIAN_COLUMNS] = cross
    return _Poses(ankles.reshape(k, 6), jacobian, hips, frames, axes, centres)


def _pose_of(poses: _Poses, row: int) -> _Pose:
    """One row of :class:`_Poses` as the plain-float :class:`_Pose` of the one-walk solver."""
    frames = [tuple(frame) for frame in poses.frames[row].reshape(N_DOF, 9).tolist()]
    return _Pose(frames, [tuple(axis) for axis in poses.axes[row].tolist()],
                 [tuple(centre) for centre in poses.centres[row].tolist()])


def _larger_norms(offset: np.ndarray) -> np.ndarray:
    """:func:`_larger_norm` of (k, 6) offsets: (k,) metres."""
    o = offset
    left = o[:, 0] * o[:, 0] + o[:, 1] * o[:, 1] + o[:, 2] * o[:, 2]
    right = o[:, 3] * o[:, 3] + o[:, 4] * o[:, 4] + o[:, 5] * o[:, 5]
    return np.sqrt(np.maximum(left, right))


def _bounded_rows(step: np.ndarray, largest: float) -> np.ndarray:
    """:func:`_bounded` of (k, 11) steps, row by row."""
    biggest = np.abs(step).max(axis=1)
    return np.where((biggest <= largest)[:, None], step, step * (largest / np.where(biggest > 0, biggest, 1.0))[:, None])


def _pinv_solve_rows(jacobian: np.ndarray, weight_inverse: np.ndarray, q: np.ndarray, settings: IKSettings,
                     rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_weighted_pinv_solve` of (k, 6, 11) Jacobians, (k, 11, 11) weights, (k, 11) angles and
    (k, 6, 2) right-hand sides: (k, 11, 2) and the (k,) dampings."""
    weighted = jacobian @ weight_inverse
    gram = weighted @ jacobian.transpose(0, 2, 1)
    damping = np.zeros(len(q))
    straight = np.flatnonzero(np.minimum(np.abs(q[:, _KNEES["right"]]), np.abs(q[:, _KNEES["left"]]))
                              < settings.straight_knee)
    if len(straight):
        smallest = np.sqrt(np.maximum(np.linalg.eigvalsh(gram[straight])[:, 0], 0.0))
        damped = smallest < settings.damping_threshold
        damping[straight[damped]] = settings.damping_max * np.sqrt(
            1.0 - (smallest[damped] / settings.damping_threshold) ** 2)
        gram[straight[damped]] += (damping[straight[damped]] ** 2)[:, None, None] * np.eye(6)
    try:
        solution = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:  # one of them singular: each on its own, as the one-walk solver does
        solution = np.stack([_solve_or_pinv(g, r) for g, r in zip(gram, rhs)])
    return weighted.transpose(0, 2, 1) @ solution, damping


def _solve_or_pinv(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(gram) @ rhs


@dataclass
class _Batch:
    """The poses being solved for several walks at once, one row each (the :class:`_State` of each)."""

    q: np.ndarray  # (k, 11)
    poses: _Poses
    weight_inverse: np.ndarray  # (k, 11, 11)
    bend: np.ndarray  # (k, 6)
    expected_bend: np.ndarray  # (k, 6)

    def state(self, row: int) -> _State:
        """One row as the one-walk solver's state."""
        return _State(self.q[row].copy(), _pose_of(self.poses, row), self.poses.ankles[row].copy(),
                      self.poses.jacobian[row].copy(), self.weight_inverse[row], self.bend[row].copy(),
                      self.expected_bend[row].copy())

    def set_state(self, chain: _Chain, row: int, state: _State) -> None:
        """One row set from a one-walk solver's state (its pose recomputed the batched way)."""
        self.q[row] = state.q
        self.bend[row], self.expected_bend[row] = state.bend, state.expected_bend
        self.weight_inverse[row] = state.weight_inverse
        one = _poses(chain, state.q[None])
        for name in _PER_POSE:
            getattr(self.poses, name)[row] = getattr(one, name)[0]


def _step_rows(chain: _Chain, batch: _Batch, rows: np.ndarray, target: np.ndarray, settings: IKSettings,
               first: bool) -> np.ndarray:
    """One iteration of equation (1) for the batch's ``rows`` toward their (k, 6) targets, as
    :func:`_solve_frame` does each; returns the (k,) dampings used."""
    q, poses = batch.q[rows], batch.poses
    ankles, jacobian = poses.ankles[rows], poses.jacobian[rows]
    offset = target - ankles
    asked, size = offset, _larger_norms(offset)
    if first:
        expected = batch.expected_bend[rows]
        use = _larger_norms(expected) < 0.5 * size
        asked = np.where(use[:, None], offset - expected, offset)
        size = np.where(use, _larger_norms(asked), size)
    delta = -settings.weight_limits * _limit_gradient(chain, q)
    delta = delta + settings.weight_stance * chain.stance_mask * (chain.rest - q)
    rhs = np.stack([asked * np.minimum(1.0, settings.max_task_step / size)[:, None],
                    (jacobian @ delta[:, :, None])[:, :, 0]], axis=2)
    moves, damping = _pinv_solve_rows(jacobian, batch.weight_inverse[rows], q, settings, rhs)
    secondary = settings.null_gain * (delta - moves[:, :, 1])
    step = _bounded_rows(moves[:, :, 0], settings.max_joint_step) + _bounded_rows(secondary, settings.max_null_step)
    new_q = np.minimum(np.maximum(q + step, chain.inside_lower), chain.inside_upper)
    new = _poses(chain, new_q)
    if first:
        bend = new.ankles - ankles - (jacobian @ (new_q - q)[:, :, None])[:, :, 0]
        batch.bend[rows], batch.expected_bend[rows] = bend, 2.0 * bend - batch.bend[rows]
    batch.q[rows] = new_q
    for name in _PER_POSE:
        getattr(poses, name)[rows] = getattr(new, name)
    return damping


def _solve_frame_rows(chain: _Chain, batch: _Batch, rows: np.ndarray, targets: np.ndarray, settings: IKSettings,
                      cap: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_solve_frame` for the batch's ``rows`` (k,) toward their (k, 6) targets, iterating
    those not yet within tolerance: their (k,) errors, iterations and largest dampings."""
    error, iterations, largest = np.empty(len(rows)), np.zeros(len(rows), dtype=int), np.zeros(len(rows))
    going = np.ones(len(rows), dtype=bool)
    for iteration in range(cap + 1):
        now = _larger_norms(targets - batch.poses.ankles[rows])
        stop = going & ((now < settings.tolerance) | (iteration == cap))
        error[stop], iterations[stop] = now[stop], iteration
        going &= ~stop
        if not going.any():
            break
        moving = np.flatnonzero(going)
        damping = _step_rows(chain, batch, rows[moving], targets[moving], settings, iteration == 0)
        largest[moving] = np.maximum(largest[moving], damping)
    return error, iterations, largest


def _inertia_rows(chain: _Chain, poses: _Poses, rows: np.ndarray) -> np.ndarray:
    """:meth:`_Chain.inertia` of the batch's ``rows``: (k, 11, 11), the same arithmetic on arrays of poses."""
    table, k = chain._segments, len(rows)
    axes, centres = poses.axes[rows], poses.centres[rows]
    vectors = np.concatenate([axes, centres, poses.frames[rows][:, list(_LONG_AXES)][..., 2]], axis=1)
    directions = vectors[:, table.direction_rows]
    masses_centres = centres[:, table.proximal] - table.proximal_to_centre * directions
    segment, dof = table.pairs
    pair_axes = axes[:, dof]
    lever = masses_centres[:, segment] - centres[:, table.pair_pivots]
    linear, angular = np.zeros((2, k, N_DOF * 3 * len(table.isotropic)))
    linear[:, table.pair_cells] = (table.root_masses * (
        pair_axes[..., _NEXT] * lever[..., _AFTER] - pair_axes[..., _AFTER] * lever[..., _NEXT])).reshape(k, -1)
    angular[:, table.pair_cells] = (table.root_isotropic * pair_axes).reshape(k, -1)
    along = np.zeros((k, N_DOF * len(table.isotropic)))
    along[:, table.pair_segment_cells] = np.einsum("kpa,kpa->kp", pair_axes, directions[:, segment])
    linear, angular = linear.reshape(k, N_DOF, -1), angular.reshape(k, N_DOF, -1)
    along = along.reshape(k, N_DOF, -1)
    return (linear @ linear.transpose(0, 2, 1) + angular @ angular.transpose(0, 2, 1)
            + (along * table.anisotropic) @ along.transpose(0, 2, 1))


def solve_many(skeleton: Skeleton, targets: list[tuple[np.ndarray, np.ndarray]],
               settings: IKSettings | None = None) -> list[IKResult | SolveError]:
    """:func:`solve` for several walks of one skeleton at once, frame by frame (each warm-started
    from its own previous frame, as :func:`solve` does), the iterations of all the walks done as
    array operations: the same angles, bit for bit (tests/test_fast_paths.py).

    Parameters
    ----------
    skeleton : Skeleton
    targets : list of (ankle_left, ankle_right)
        Each walk's (n_frames, 3) targets, metres (the walks' frame counts may differ).
    settings : IKSettings, optional
        With ``on_unreachable="closest"``, each walk is solved by :func:`solve`.

    Returns
    -------
    list of IKResult or SolveError
        Per walk, its result, or the error :func:`solve` would raise. The results' arrays are views of
        the batch's: they are all freed with the last of them.
    """
    settings = settings or IKSettings()
    if settings.on_unreachable == "closest" or len(targets) <= 1:
        return [_solved_or_error(skeleton, left, right, settings) for left, right in targets]
    chain = _Chain(skeleton)
    wanted = [np.concatenate([np.asarray(left, float), np.asarray(right, float)], axis=1) for left, right in targets]
    count = len(wanted)
    frames = np.array([len(w) for w in wanted])
    longest = int(frames.max(initial=0))
    # every walk's frames side by side (rows of walks, columns of frames): each frame's bookkeeping one
    # array operation over the walks; each walk's result views of its own row (not copies: the walks'
    # results and the batch's arrays are not both held)
    targets_all = np.zeros((count, longest, 6))
    for b, w in enumerate(wanted):
        targets_all[b, :len(w)] = w
    angles, inertia = np.empty((count, longest, N_DOF)), np.empty((count, longest, N_DOF, N_DOF))
    error, iterations, damping = (np.empty((count, longest), dtype=kind) for kind in (float, int, float))
    q = np.tile(np.clip(chain.rest, chain.inside_lower, chain.inside_upper), (count, 1))
    batch = _Batch(q, _poses(chain, q), np.empty((count, N_DOF, N_DOF)), np.zeros((count, 6)), np.zeros((count, 6)))
    failed: dict[int, SolveError] = {}
    solving = np.ones(count, dtype=bool)  # not failed
    for frame in range(longest):
        rows = np.flatnonzero(solving & (frame < frames))
        if len(rows) == 0:
            break
        if frame % settings.inertia_every == 0:
            updated = _inertia_rows(chain, batch.poses, rows)
            scale = np.trace(updated, axis1=1, axis2=2) / N_DOF
            batch.weight_inverse[rows] = np.linalg.inv(
                (1.0 - settings.weight_energy) * np.eye(N_DOF) + (settings.weight_energy / scale)[:, None, None] * updated)
            inertia[rows, frame] = updated
        else:
            inertia[rows, frame] = inertia[rows, frame - 1]
        cap = settings.max_iterations_first if frame == 0 else settings.max_iterations
        found = _solve_frame_rows(chain, batch, rows, targets_all[rows, frame], settings, cap)
        if frame == 0:
            batch.bend[rows], batch.expected_bend[rows] = 0.0, 0.0
        error[rows, frame], iterations[rows, frame], damping[rows, frame] = found
        for b in rows[found[0] >= settings.tolerance]:
            state = _retry(chain, batch.state(b), targets_all[b, frame], settings, error[b], iterations[b],
                           damping[b], frame)
            batch.set_state(chain, b, state)
            if error[b, frame] >= settings.tolerance:
                try:
                    _check_reach(chain, state.pose, targets_all[b, frame].reshape(2, 3), frame, settings)
                except SolveError as unreachable:
                    failed[b], solving[b] = unreachable, False
        angles[rows, frame] = batch.q[rows]
    return [failed[b] if b in failed else _result_or_error(
        chain, *(part[b, :frames[b]] for part in (angles, error, iterations, damping, inertia)), settings)
        for b in range(count)]


def _result_or_error(*arrays_and_settings) -> IKResult | SolveError:
    try:
        return _result(*arrays_and_settings)
    except SolveError as error:
        return error


def _solved_or_error(skeleton: Skeleton, left: np.ndarray, right: np.ndarray, settings: IKSettings) -> IKResult | SolveError:
    try:
        return solve(skeleton, left, right, settings)
    except SolveError as error:
        return error
