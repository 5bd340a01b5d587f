"""A loaded walk database, as the stages after it read it: its walks as objects built on first use
(:class:`WalkList`), what retrieval reads of every walk as arrays (:class:`WalkPool`), and the
:class:`Database` that holds them. Building, writing and loading are :mod:`gaitexport.database.build`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..model.poulaine import MIRROR_Y, HermiteLoop
from ..model.speed import AverageSpeedProfile

__all__ = ["Walk", "WalkList", "WalkPool", "Database", "Columns", "held_as_columns"]

_MISSING = object()
"""What :meth:`WalkPool.remembered` finds for a key it does not keep."""


@dataclass(frozen=True)
class Walk:
    """One walk of a database, as arrays (SI units).

    Attributes
    ----------
    id, subject, side, source : str
    leg_length : float
        Femur + tibia of that side, metres: the scale of the normalised model.
    loop : HermiteLoop
        The model normalised by the leg length (points and tangents divided by it).
    step, spacing, stance_height : float
        Metres (paper §3.3).
    hip, knee : float
        Reference-stance angles, radians.
    duration, speed : float
        Seconds, m/s.
    timing : {"measured", "nominal"}
        How the duration and speed are known.
    time : (PHASE_SAMPLES,) float array, seconds
    poulaine : (PHASE_SAMPLES, 3) float array, metres
        The measured poulaine, resampled.
    record : dict
        The walk as stored.
    """

    id: str
    subject: str
    side: str
    source: str
    leg_length: float
    loop: HermiteLoop
    step: float
    spacing: float
    stance_height: float
    hip: float
    knee: float
    duration: float
    speed: float
    timing: str
    time: np.ndarray
    poulaine: np.ndarray
    record: dict[str, Any]

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> Walk:
        """A walk from its stored JSON record."""
        model = record["model"]
        parameters = record["parameters"]
        return cls(
            id=record["id"],
            subject=record["subject"],
            side=record["side"],
            source=record["provenance"]["source"],
            leg_length=parameters["leg_length_m"],
            loop=HermiteLoop(model["points"], model["tangents"], model["phases"]),
            step=parameters["step_m"],
            spacing=parameters["spacing_m"],
            stance_height=parameters["stance_height_m"],
            hip=parameters["hip_rad"],
            knee=parameters["knee_rad"],
            duration=parameters["duration_s"],
            speed=parameters["speed_m_s"],
            timing=record["timing"]["how"],
            time=np.asarray(record["measured"]["time_s"]),
            poulaine=np.asarray(record["measured"]["poulaine_m"]),
            record=record,
        )


Columns = dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]]
"""Walk member path -> (values (n_walks, ...) float array, (n_walks,) bool: which walks have it)."""


def held_as_columns(records: list[dict[str, Any]]) -> Columns:
    """The members of the JSON form's records made of floats, of one shape in every record that has
    them, taken out of the records and held as the columns form holds them: 8 bytes a number, where a
    Python float in a list takes 32 (the default database's 150,000 numbers: 1.2 MB, not 4.8).
    :class:`WalkList` makes each record whole on use. A number written without a decimal point (or a
    boolean, which the schema refuses there) among a member's floats is then a float of its value.

    Parameters
    ----------
    records : list of dict
        The walks' records as parsed (a validated document's ``walks``), changed in place: their
        column members taken out.

    Returns
    -------
    Columns
        Per member path, its (n_walks, ...) read-only float array (NaN where a record lacks it) and
        which records have it.
    """
    columns: Columns = {}
    _hold(list(records), (), columns)
    return columns


def _hold(parents: list[dict[str, Any] | None], prefix: tuple[str, ...], columns: Columns) -> None:
    """:func:`held_as_columns` of the members at ``prefix`` of each record (``parents``: each record's
    object there, None where it has none), in the order of their paths."""
    for key in sorted(set().union(*(parent for parent in parents if parent is not None))):
        values = [None if parent is None else parent.get(key) for parent in parents]
        if any(isinstance(value, dict) for value in values):  # an object: its members (a leaf beside it stays)
            _hold([value if isinstance(value, dict) else None for value in values], (*prefix, key), columns)
            continue
        present = np.array([value is not None for value in values])
        try:
            stacked = np.array([value for value in values if value is not None])
        except ValueError:  # of several shapes
            continue
        if stacked.dtype != np.float64 or 0 in stacked.shape:  # ints, bools, text, nulls: as written
            continue
        held = np.full((len(parents), *stacked.shape[1:]), np.nan)
        held[present] = stacked
        held.setflags(write=False)
        columns[(*prefix, key)] = (held, present)
        for parent, there in zip(parents, present):
            if there:
                del parent[key]


def _copied(value: Any) -> Any:
    """A copy of a JSON value's lists and dicts (its strings and numbers are immutable)."""
    if isinstance(value, dict):
        return {key: _copied(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_copied(item) for item in value]
    return value


def _merged(record: dict[str, Any], columns: Columns, row: int) -> dict[str, Any]:
    """A walk's whole record: a copy of its record without its column members (whose values the
    columns form's tables share between walks) with its rows of the columns put in (read-only views);
    the checks of the loads guarantee every parent is there."""
    whole = _copied(record)
    for key, (values, present) in columns.items():
        if present[row]:
            _member(whole, key[:-1])[key[-1]] = values[row]
    return whole


def _member(record: dict[str, Any], key: tuple[str, ...]) -> Any:
    for part in key:
        record = record[part]
    return record


class WalkList(Sequence):
    """A loaded database's walks, each :class:`Walk` built on first use: a command that uses a few
    donors of thousands of walks builds those few. What retrieval reads of every walk comes by
    member (:meth:`column`, :meth:`member`) without building any.

    Parameters
    ----------
    records : sequence of dict
        The walks' records: whole (the JSON form, a list), or without the members in ``columns``
        (the columns form's tables, :class:`gaitexport.database.columns.SharedRecords`: each record made on
        use, a member of every walk read with its ``member``; or the JSON form's records whose floats
        :func:`held_as_columns` took out).
    columns : Columns, optional
        The columns form's arrays (:mod:`gaitexport.database.columns`), checked, or those of
        :func:`held_as_columns`.
    """

    def __init__(self, records: Sequence[dict[str, Any]], columns: Columns | None = None) -> None:
        self._records = records
        self._columns = columns or {}
        self._whole: list[dict[str, Any] | None] = list(records) if not self._columns else [None] * len(records)
        self._walks: list[Walk | None] = [None] * len(records)
        self._positions: dict[str, int] | None = None
        self.records = _Records(self)

    def __len__(self) -> int:
        return len(self._records)

    def __getitem__(self, k: int | slice) -> Walk | list[Walk]:
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        k = range(len(self))[k]
        if self._walks[k] is None:
            self._walks[k] = Walk.from_record(self.record(k))
        return self._walks[k]

    def built(self) -> int:
        """How many walks have been built so far (what a command paid for)."""
        return sum(walk is not None for walk in self._walks)

    def record(self, k: int) -> dict[str, Any]:
        """Walk ``k``'s whole record (made on first use: its column rows put in, as read-only views)."""
        if self._whole[k] is None:
            self._whole[k] = _merged(self._records[k], self._columns, k)
        return self._whole[k]

    def column(self, key: tuple[str, ...]) -> np.ndarray:
        """(n_walks, ...) float array of a numeric member every walk has (``("parameters", "step_m")``)."""
        if key in self._columns:
            return self._columns[key][0]
        return np.array([_member(record, key) for record in self._records], dtype=float)

    def member(self, key: tuple[str, ...]) -> list[Any]:
        """A member of every walk that no column holds (``("side",)``, ``("timing", "how")``)."""
        if hasattr(self._records, "member"):
            return self._records.member(key)
        if len(key) == 1:
            return [record[key[0]] for record in self._records]
        if len(key) == 2:
            return [record[key[0]][key[1]] for record in self._records]
        return [_member(record, key) for record in self._records]

    def position(self, walk_id: str) -> int:
        """Where the walk of an id is (the first of that id)."""
        if self._positions is None:
            self._positions = {}
            for k, each in enumerate(self.member(("id",))):
                self._positions.setdefault(each, k)
        return self._positions[walk_id]


class _Records(Sequence):
    """The whole records of a :class:`WalkList`, as the document's ``walks``."""

    def __init__(self, walks: WalkList) -> None:
        self._walks = walks

    def __len__(self) -> int:
        return len(self._walks)

    def __getitem__(self, k: int | slice) -> dict[str, Any] | list[dict[str, Any]]:
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        return self._walks.record(range(len(self))[k])


def _event_offsets(walks: WalkList, phases: np.ndarray) -> np.ndarray:
    """(n_walks, 2) each walk's recorded foot strike and foot off less its points 2 and 4 (fractions of
    the cycle, within half a cycle), NaN where the file recorded no event."""
    recorded = np.array(walks.member(("parameters", "events_from_file")), dtype=bool)
    events = np.stack([walks.column(("parameters", "foot_strike_phase")), walks.column(("parameters", "foot_off_phase"))],
                      axis=1)
    offsets = np.mod(events - phases[:, [1, 3]] + 0.5, 1.0) - 0.5
    offsets[~recorded] = np.nan
    return offsets


class WalkPool:
    """Walks that a retarget draws from, with what retrieval reads of every walk as arrays, built
    once per database: choosing donors is a few vectorised operations, whatever the number of walks,
    and a pool without one subject (leave-one-subject-out) is a selection of rows of the per-walk
    values; the models and profiles stay the database's, read through :attr:`index`.

    Parameters
    ----------
    walks : WalkList
        The database's walks; the pool holds rows ``index`` of them (default: all).

    Attributes
    ----------
    index : (n,) int array
        Positions of the pool's walks in ``walks``.
    ratio : dict of str to (n,) float array
        ``step``, ``spacing`` and ``stance_height`` over the leg length.
    leg_length, duration, speed, step : (n,) float arrays
        Metres, seconds, m/s, metres.
    measured : (n,) bool array
        Timing measured (not time-normalised).
    """

    _ROWS = ("ratio", "leg_length", "duration", "speed", "step", "measured")

    def __init__(self, walks: WalkList, index: np.ndarray | None = None, rows: dict[str, Any] | None = None,
                 shared: dict[str, np.ndarray] | None = None) -> None:
        self.walks = walks
        self.index = np.arange(len(walks)) if index is None else index
        rows = self._rows_of(walks) if rows is None else rows
        for name in self._ROWS:
            setattr(self, name, rows[name])
        self._shared = self._shared_of(walks, rows["measured"]) if shared is None else shared
        self._subjects: dict[str, np.ndarray] | None = None
        self._remembered: dict[str, dict[Any, Any]] = {}

    def remembered(self, name: str, key: Any, make: Callable[[], Any], size: int = 1) -> Any:
        """What ``make()`` gives, kept per ``name`` with its ``key`` (the last ``size`` keys made per
        name: bounded), so that a step asked the same again finds it: a validation asks twice per walk, a
        sweep's hypotheses of one step ask alike, and so do those of one spacing in every step's row."""
        kept = self._remembered.setdefault(name, {})
        value = kept.get(key, _MISSING)  # one read: threads never see a key without its value
        if value is _MISSING:
            value = make()
            if len(kept) >= size:
                try:  # the oldest key (unless another thread took one first)
                    kept.pop(next(iter(kept)), None)
                except (StopIteration, RuntimeError):
                    pass
            kept[key] = value
        return value

    @staticmethod
    def _rows_of(walks: WalkList) -> dict[str, Any]:
        parameter = {name: walks.column(("parameters", name)) for name in
                     ("leg_length_m", "step_m", "spacing_m", "stance_height_m", "duration_s", "speed_m_s")}
        leg = parameter["leg_length_m"]
        return {
            "ratio": {name: parameter[f"{name}_m"] / leg for name in ("step", "spacing", "stance_height")},
            "leg_length": leg,
            "duration": parameter["duration_s"],
            "speed": parameter["speed_m_s"],
            "step": parameter["step_m"],
            "measured": np.array([how == "measured" for how in walks.member(("timing", "how"))], dtype=bool),
        }

    @staticmethod
    def _shared_of(walks: WalkList, measured: np.ndarray) -> dict[str, np.ndarray]:
        """Every walk's model as a left-side template (right walks mirrored, y -> -y), its speed
        profile and labels, and the profiles' sums (of the walks with ``measured`` timing, of all)."""
        right = np.array([side == "right" for side in walks.member(("side",))], dtype=bool)
        sign = np.where(right[:, None, None], MIRROR_Y, 1.0)
        profiles = walks.column(("speed_profile",)).reshape(len(walks), -1)
        phases = walks.column(("model", "phases")).reshape(-1, 4)
        offsets = _event_offsets(walks, phases)
        known = offsets[np.isfinite(offsets).all(axis=1)]
        mean_offsets = known.mean(axis=0) if len(known) else np.zeros(2)
        mean_offsets.setflags(write=False)
        return {
            "points": walks.column(("model", "points")).reshape(-1, 4, 3) * sign,
            "tangents": walks.column(("model", "tangents")).reshape(-1, 4, 3) * sign,
            "phases": phases,
            "event_offsets": offsets,
            "mean_event_offsets": mean_offsets,
            "profiles": profiles,
            "measured": measured,
            "labels": list(zip(walks.member(("id",)), walks.member(("subject",)), walks.member(("stance_class",)))),
            "timed_sum": profiles[measured].sum(axis=0),
            "all_sum": profiles.sum(axis=0),
        }

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> Walk:
        return self.walks[self.index[k]]

    def __iter__(self) -> Iterator[Walk]:
        return (self.walks[k] for k in self.index)

    def rows(self, keep: np.ndarray) -> WalkPool:
        """The pool of the rows ``keep`` (a bool mask or positions in this pool)."""
        rows = {name: ({key: value[keep] for key, value in getattr(self, name).items()} if name == "ratio"
                       else getattr(self, name)[keep]) for name in self._ROWS}
        return WalkPool(self.walks, self.index[keep], rows, self._shared)

    def labels(self, positions: np.ndarray) -> list[tuple[str, str, str]]:
        """(id, subject, stance class) of the walks at ``positions`` in this pool, without building them."""
        everyone = self._shared["labels"]
        return [everyone[k] for k in self.index[positions]]

    def event_offsets(self, positions: np.ndarray) -> np.ndarray:
        """(k, 2) the recorded foot strike and foot off of the walks at ``positions`` in this pool, each
        from its poulaine's point 2 and point 4 (fractions of the cycle); NaN for a walk whose events
        were not in its file (they were put at those points)."""
        return self._shared["event_offsets"][self.index[positions]]

    def mean_event_offsets(self) -> np.ndarray:
        """(2,) the mean of :meth:`event_offsets` over the database's walks whose files recorded their
        events; zeros when none did (found once per database, read-only)."""
        return self._shared["mean_event_offsets"]

    def database_wide(self, name: str, make: Callable[[], np.ndarray]) -> np.ndarray:
        """``make()``, an array over every walk of the database whatever this pool (made from
        :meth:`all_models` and the like; read it through :attr:`index`): made once per database, kept with
        its shared arrays under ``name``, read-only."""
        table = self._shared.get(name)
        if table is None:
            table = make()
            table.setflags(write=False)
            table = self._shared.setdefault(name, table)
        return table

    def models(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Left-side templates of the walks at ``positions`` in this pool: points (k, 4, 3) and
        tangents (k, 4, 3) over the leg length (tangents per unit phase), phases (k, 4)."""
        rows = self.index[positions]
        return self._shared["points"][rows], self._shared["tangents"][rows], self._shared["phases"][rows]

    def all_models(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Left-side templates of every walk of the database, whatever the pool (read them through
        :attr:`index`): points (N, 4, 3) and tangents (N, 4, 3) over the leg length, phases (N, 4)."""
        return self._shared["points"], self._shared["tangents"], self._shared["phases"]

    @cached_property
    def timed(self) -> WalkPool:
        """The walks whose timing is measured (nominal walks give shape, never timing)."""
        return self.rows(self.measured)

    def profile_samples(self) -> np.ndarray:
        """(PHASE_SAMPLES,) the mean speed profile the ASP is fitted to: of the walks with measured
        timing, of every walk when none is (as :func:`gaitexport.database.build.timed_profiles`). A pool of most of the
        database's walks takes the database's sum less the walks it lacks."""
        timed = self.measured.any()
        rows = self.index[self.measured] if timed else self.index
        total = self._shared["timed_sum"] if timed else self._shared["all_sum"]
        lacking = np.ones(len(self.walks), dtype=bool)
        lacking[rows] = False
        if timed:
            lacking &= self._shared["measured"]
        if lacking.sum() < len(rows):
            return (total - self._shared["profiles"][lacking].sum(axis=0)) / len(rows)
        return self._shared["profiles"][rows].mean(axis=0)

    def subjects(self) -> dict[str, np.ndarray]:
        """Subject -> positions of its walks in this pool (subjects sorted)."""
        if self._subjects is None:
            everyone = self.walks.member(("subject",))
            names = np.array([everyone[k] for k in self.index], dtype=str)
            unique, codes = np.unique(names, return_inverse=True)
            order = np.argsort(codes, kind="stable")
            starts = np.searchsorted(codes[order], np.arange(len(unique) + 1))
            self._subjects = {str(name): order[starts[k]:starts[k + 1]] for k, name in enumerate(unique)}
        return self._subjects


@dataclass(frozen=True)
class Database:
    """A loaded walk database: its ``document`` as read (of the columns form, or of the JSON form
    loaded ``compact``, ``document["walks"]`` a sequence that makes each record whole on first use),
    its walks, its average speed profile."""

    path: Path
    document: dict[str, Any]
    walks: WalkList
    speed_profile: AverageSpeedProfile

    @cached_property
    def pool(self) -> WalkPool:
        """Every walk, as retrieval reads them (built on first use)."""
        return WalkPool(self.walks)

    @property
    def id(self) -> str:
        """The content hash that assets cite."""
        return self.document["id"]

    @property
    def name(self) -> str:
        """The database's name."""
        return self.document["name"]
