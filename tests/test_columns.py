"""The database's columns form (.npz): the same walks as the JSON form, read by numpy's and
zipfile's own readers, its id the header's hash, and every damaged or edited file refused in one
line naming the member or the walk's JSON path."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gaitexport.database.columns import GENERATOR, HEADER, columns_bytes
from gaitexport.database.document import load_database, whole_document, write_database
from gaitexport.database.walks import held_as_columns
from gaitexport.errors import DatabaseError
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import retarget
from gaitexport.model.chain import Skeleton
from gaitexport.resources import DEFAULT_DATABASE

from fuzzing import BYTE_MUTATIONS, mutate_json, run_cli
from paths import FIXTURES

DEFAULT = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
LUCY = Skeleton.symmetric(0.2650, 0.2729, 0.2)


@pytest.fixture(scope="module")
def npz(tmp_path_factory) -> Path:
    """The default database written as columns."""
    return write_database(json.loads(json.dumps(DEFAULT)), tmp_path_factory.mktemp("columns") / "default.npz")


def test_the_columns_hold_the_json_forms_walks_exactly(npz):
    database = load_database(npz)
    assert whole_document(database)["walks"] == DEFAULT["walks"]
    assert database.document["rejected"] == DEFAULT["rejected"] and database.name == DEFAULT["name"]
    from_json, from_columns = (retarget(load_database(path), LUCY, Hypotheses(step=0.35, spacing=0.04))
                               for path in (DEFAULT_DATABASE, npz))
    np.testing.assert_array_equal(from_columns.loop_left.points, from_json.loop_left.points)
    assert from_columns.chosen == from_json.chosen and from_columns.duration == from_json.duration


def test_a_compact_load_holds_the_json_forms_numbers_as_arrays_and_the_same_walks(tmp_path):
    """The default database loaded ``compact`` (as a sweep's workers hold it): its walks' float members
    arrays, the same records, the same file written back, the same walk retargeted."""
    compact = load_database(DEFAULT_DATABASE, compact=True)
    record = compact.walks.record(3)
    assert isinstance(record["measured"]["poulaine_m"], np.ndarray) and record["measured"]["poulaine_m"].shape == (101, 3)
    assert record["id"] == DEFAULT["walks"][3]["id"] and record["timing"] == DEFAULT["walks"][3]["timing"]
    assert whole_document(compact)["walks"] == DEFAULT["walks"]
    assert write_database(whole_document(compact), tmp_path / "again.json").read_bytes() == DEFAULT_DATABASE.read_bytes()
    plain, held = (retarget(database, LUCY, Hypotheses(step=0.35, spacing=0.04)) for database in
                   (load_database(DEFAULT_DATABASE), compact))
    np.testing.assert_array_equal(held.loop_left.points, plain.loop_left.points)
    assert held.chosen == plain.chosen and held.duration == plain.duration


def test_only_members_of_floats_of_one_shape_are_held_as_columns():
    """What :func:`held_as_columns` takes out of the records: floats of one shape in every record that
    has them (a record without one: NaN and absent); ints, bools, text, nulls, empty lists and members of
    several shapes stay as written, and so does a leaf where other records have an object; a whole number
    among floats becomes a float of its value."""
    records = [{"a": [1.0, 2.0], "b": {"c": 1.5, "d": True}, "n": [1, 2], "t": "x", "r": [1.0], "e": [], "z": None,
                "m": [0.5, 2], "q": {"s": 1.0}},
               {"a": [3.0, 4.0], "b": {"d": False}, "n": [3, 4], "t": "y", "r": [1.0, 2.0], "e": [], "z": 0.5,
                "m": [1.5, 3.0], "q": 2.5}]
    columns = held_as_columns(records)
    assert list(columns) == [("a",), ("b", "c"), ("m",), ("q", "s"), ("z",)]  # in the order of their paths
    assert columns[("q", "s")][1].tolist() == [True, False]
    np.testing.assert_array_equal(columns[("a",)][0], [[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(columns[("b", "c")][0], [1.5, np.nan])
    assert columns[("b", "c")][1].tolist() == [True, False] and columns[("z",)][1].tolist() == [False, True]
    assert columns[("m",)][0].tolist() == [[0.5, 2.0], [1.5, 3.0]] and not columns[("a",)][0].flags.writeable
    assert records == [{"b": {"d": True}, "n": [1, 2], "t": "x", "r": [1.0], "e": [], "z": None, "q": {}},
                       {"b": {"d": False}, "n": [3, 4], "t": "y", "r": [1.0, 2.0], "e": [], "q": 2.5}]


def test_numpy_and_zipfile_read_it_and_the_id_is_the_headers_hash(npz):
    with zipfile.ZipFile(npz) as archive:
        assert archive.testzip() is None
        infos = archive.infolist()
        assert all(info.compress_type == zipfile.ZIP_STORED and info.date_time == (1980, 1, 1, 0, 0, 0)
                   for info in infos)
        header = archive.read(HEADER)
    with np.load(npz, allow_pickle=False) as arrays:
        poulaines = arrays["measured.poulaine_m"]
        pitch = arrays["foot.pitch_rad"]
    assert poulaines.shape == (len(DEFAULT["walks"]), 101, 3) and poulaines.dtype == np.float64
    np.testing.assert_array_equal(poulaines[7], DEFAULT["walks"][7]["measured"]["poulaine_m"])
    without_foot = [k for k, walk in enumerate(DEFAULT["walks"]) if "foot" not in walk]
    assert without_foot and np.isnan(pitch[without_foot]).all()
    assert load_database(npz).id == hashlib.sha256(header).hexdigest() != DEFAULT["id"]


def test_the_angles_and_arms_are_columns_with_nan_where_a_walk_has_none(npz):
    """Each walk's 101-point angle curves are float64 columns (walks x 101); a walk without an ankle or
    without arms has a row of NaN there, and its record has no such member once read back; the sources
    are the header's."""
    with np.load(npz, allow_pickle=False) as arrays:
        knee, ankle, shoulder = (arrays[name] for name in ("angles.knee_rad", "angles.ankle_rad", "arms.shoulder_rad"))
    walks = DEFAULT["walks"]
    assert knee.shape == ankle.shape == shoulder.shape == (len(walks), 101)
    np.testing.assert_array_equal(knee[3], walks[3]["angles"]["knee_rad"])
    without_ankle = [k for k, w in enumerate(walks) if "ankle_rad" not in w["angles"]]
    without_arms = [k for k, w in enumerate(walks) if "arms" not in w]
    with_arms = [k for k, w in enumerate(walks) if "arms" in w]
    assert without_arms and with_arms and np.isnan(shoulder[without_arms]).all()
    assert np.isfinite(shoulder[with_arms]).all() and np.isnan(ankle[without_ankle]).all()
    again = load_database(npz).document["walks"]
    assert [("arms" in w) for w in again] == [("arms" in w) for w in walks]
    assert all(w["angles"]["source"] == v["angles"]["source"] for w, v in zip(again, walks))


def test_the_same_walks_give_the_same_bytes(npz, tmp_path):
    again = write_database(json.loads(json.dumps(DEFAULT)), tmp_path / "again.npz")
    assert again.read_bytes() == npz.read_bytes()


def _rezipped(source: Path, target: Path, change) -> Path:
    """A copy of the ZIP with ``change(members)`` applied to its members (name -> bytes), stored."""
    with zipfile.ZipFile(source) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    change(members)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for name, blob in members.items():
            archive.writestr(name, blob)
    target.write_bytes(buffer.getvalue())
    return target


def _header(members) -> dict:
    return json.loads(members[HEADER])


def _set_header(members, header) -> None:
    members[HEADER] = json.dumps(header).encode()


def _replace_column(members, name, array) -> None:
    """A column replaced with its hash recomputed: only the checks of values can refuse it."""
    buffer = io.BytesIO()
    np.save(buffer, array)
    members[f"{name.replace('/', '.')}.npy"] = buffer.getvalue()
    header = _header(members)
    header["columns"][name] = {"shape": list(array.shape[1:]), "sha256": hashlib.sha256(buffer.getvalue()).hexdigest()}
    _set_header(members, header)


def _column(npz: Path, name: str) -> np.ndarray:
    with np.load(npz) as arrays:
        return arrays[name.replace("/", ".")].copy()


def _negative_leg(members, npz):
    legs = _column(npz, "parameters/leg_length_m")
    legs[3] = -0.5
    _replace_column(members, "parameters/leg_length_m", legs)


def _minus_inf_in_a_later_walk(members, npz):
    legs = _column(npz, "parameters/leg_length_m")
    legs[7], legs[8] = -np.inf, -0.5  # not finite first: a bound is read from finite rows only
    _replace_column(members, "parameters/leg_length_m", legs)


def _nan_poulaine(members, npz):
    values = _column(npz, "measured/poulaine_m")
    values[2] = np.nan
    _replace_column(members, "measured/poulaine_m", values)


def _inf_value(members, npz):
    values = _column(npz, "speed_profile")
    values[4, 10] = np.inf
    _replace_column(members, "speed_profile", values)


def _float32(members, npz):
    _replace_column(members, "speed_profile", _column(npz, "speed_profile").astype(np.float32))


def _objects(members, npz):
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"a": 1}] * 3, dtype=object), allow_pickle=True)
    members["speed_profile.npy"] = buffer.getvalue()
    header = _header(members)
    header["columns"]["speed_profile"]["sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    _set_header(members, header)


def _flipped_byte(members, npz):
    blob = bytearray(members["model.points.npy"])
    blob[200] ^= 1
    members["model.points.npy"] = bytes(blob)


def _missing_member(members, npz):
    del members["model.phases.npy"]


def _unknown_column(members, npz):
    header = _header(members)
    header["columns"]["parameters/colour"] = header["columns"]["speed_profile"]
    _set_header(members, header)
    members["parameters.colour.npy"] = members["speed_profile.npy"]


def _rows(members) -> tuple[list[str], np.ndarray]:
    """The names of the walks' shared members and the rows of their values (a writable copy)."""
    return sorted(_header(members)["shared"]["members"]), np.load(io.BytesIO(members["rows.npy"])).copy()


def _set_rows(members, rows) -> None:
    """The rows replaced with their hash recomputed: only the checks of the records can refuse them."""
    buffer = io.BytesIO()
    np.save(buffer, rows)
    members["rows.npy"] = buffer.getvalue()
    header = _header(members)
    header["shared"]["sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    _set_header(members, header)


def _walk_without_id(members, npz):
    names, rows = _rows(members)
    rows[5, names.index("id")] = -1
    _set_rows(members, rows)


def _pitch_without_foot(members, npz):
    names, rows = _rows(members)
    with_foot = np.flatnonzero(rows[:, names.index("foot")] >= 0)[0]
    rows[with_foot, names.index("foot")] = -1
    _set_rows(members, rows)


def _row_beyond_its_table(members, npz):
    names, rows = _rows(members)
    rows[6, names.index("provenance")] = len(_header(members)["shared"]["members"]["provenance"])
    _set_rows(members, rows)


def _flipped_row(members, npz):
    blob = bytearray(members["rows.npy"])
    blob[-3] ^= 1
    members["rows.npy"] = bytes(blob)


def _bad_value_in_a_table(members, npz):
    header = _header(members)
    header["shared"]["members"]["provenance"][3]["sha256"] = "not hexadecimal"
    _set_header(members, header)


def _walks_in_the_header(members, npz):
    header = _header(members)
    header["walks"] = [{"id": "x"}]
    _set_header(members, header)


def _layout_1(members, npz):
    header = _header(members)
    del header["layout"]
    _set_header(members, header)


def _short_loops(members, npz):
    _replace_column(members, "model/points", _column(npz, "model/points")[:, :3])


@pytest.mark.parametrize("change, field, words", [
    (_negative_leg, "/walks/3/parameters/leg_length_m", "-0.5 is less than 0.0001"),
    (_minus_inf_in_a_later_walk, "/walks/7/parameters/leg_length_m", "not a finite number"),
    (_nan_poulaine, "/walks/2/measured/poulaine_m", "missing"),
    (_inf_value, "/walks/4/speed_profile", "not a finite number"),
    (_float32, "speed_profile.npy", "not little-endian float64"),
    (_objects, "speed_profile.npy", "not little-endian float64"),
    (_flipped_byte, "model.points.npy", "does not match its hash"),
    (_missing_member, "-", "missing or unexpected"),
    (_unknown_column, "/columns", "'parameters/colour' is not a member of a walk"),
    (_walk_without_id, "/walks/5", '"id" is a required property'),
    (_pitch_without_foot, "/foot", "missing, yet its column has a value"),
    (_short_loops, "model/points", "3 values where the schema allows 4 to 4"),
    (_row_beyond_its_table, "/walks/6/provenance", "beyond its table"),
    (_flipped_row, "rows.npy", "does not match its hash"),
    (_bad_value_in_a_table, "/walks/3/provenance/sha256", "does not match"),
    (_walks_in_the_header, "/walks", "keeps the walks' records in /shared"),
    (_layout_1, "/layout", "layout 1 of the columns form, this gaitexport reads 2"),
])
def test_an_edited_or_damaged_file_is_refused_at_its_member_or_path(npz, tmp_path, change, field, words):
    case = _rezipped(npz, tmp_path / "case.npz", lambda members: change(members, npz))
    with pytest.raises(DatabaseError) as caught:
        load_database(case)
    assert field in caught.value.field and words in caught.value.problem, caught.value.one_line()
    outcome = run_cli(["db", "info", str(case)], seconds=20)
    assert outcome.problem() is None and outcome.code == 2 and str(case) in outcome.err


@pytest.mark.parametrize("member, walk, index, value, column_words", [
    (("parameters", "leg_length_m"), 3, None, -0.5, "-0.5 is less than 0.0001"),
    (("parameters", "foot_off_phase"), 5, None, 1.25, "1.25 is more than 1"),
    (("model", "phases"), 6, 3, 1.0, "1.0 is not less than 1"),
])
def test_a_column_breaks_a_bound_where_the_json_schema_validator_says_so(npz, tmp_path, member, walk, index, value,
                                                                         column_words):
    """The columns form's bounds, read from each row's extremes, refuse the walk and member that
    jsonschema-rs (not ours) refuses in the JSON form holding the same value."""
    from gaitexport.errors import InputError
    from gaitexport.io.schema import check_document

    document = json.loads(json.dumps(DEFAULT))
    parent = document["walks"][walk][member[0]]
    if index is None:
        parent[member[1]] = value
    else:
        parent[member[1]][index] = value
    with pytest.raises(InputError) as json_form:
        check_document(document, "database", "edited.json")
    where = f"/walks/{walk}/{'/'.join(member)}"
    assert json_form.value.field == where + ("" if index is None else f"/{index}")
    columns = _column(npz, "/".join(member))
    columns[(walk,) if index is None else (walk, index)] = value
    case = _rezipped(npz, tmp_path / "case.npz", lambda members: _replace_column(members, "/".join(member), columns))
    with pytest.raises(DatabaseError) as columns_form:
        load_database(case)
    assert columns_form.value.field == where and column_words in columns_form.value.problem


def test_no_hashing_thread_outlives_a_load(npz, tmp_path):
    """The members are hashed on threads while the columns are checked; a load, read whole or refused at
    a member, ends them all (a sweep's local workers fork after it)."""
    import threading

    def hashing() -> list[str]:
        return [thread.name for thread in threading.enumerate() if thread.name.startswith("gaitexport-sha256")]

    load_database(npz)
    assert not hashing()
    with pytest.raises(DatabaseError):
        load_database(_rezipped(npz, tmp_path / "flipped.npz", lambda members: _flipped_byte(members, npz)))
    assert not hashing()


def test_the_tables_are_checked_as_the_walk_schema_says_or_the_schema_is_refused():
    """Each table's values are checked against their member's schema, the required members by
    their rows: so the walk schema may hold nothing else (a keyword there would go unchecked)."""
    from gaitexport.database.columns import _WithoutColumns
    from gaitexport.resources import load_schema

    schema = json.loads(json.dumps(load_schema("database")))
    derived = _WithoutColumns(frozenset({("speed_profile",)}))
    assert "speed_profile" not in derived(schema)["properties"]["shared"]["properties"]["members"]["properties"]
    assert "speed_profile" not in derived.required() and "provenance" in derived.required()
    schema["$defs"]["walk"]["dependentRequired"] = {"foot": ["measured"]}
    with pytest.raises(ValueError, match="do not check"):
        derived(schema)


def test_a_compressed_member_or_a_zip_bomb_is_refused_without_expanding(npz, tmp_path):
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(HEADER, b"{" + b" " * (64 << 20) + b"}")
        archive.writestr(GENERATOR, b"x")
    assert bomb.stat().st_size < 1 << 20
    with pytest.raises(DatabaseError, match="compressed"):
        load_database(bomb)


def test_byte_and_document_mutations_end_in_success_or_one_line(npz, tmp_path):
    """Seeded mutations: of the file's bytes, and of the document written as columns with the
    hashes recomputed (only the checks of the header and the columns can refuse those)."""
    data = npz.read_bytes()
    failures = []
    for seed in range(45):
        case = tmp_path / f"{seed}.npz"
        if seed % 3:
            case.write_bytes(BYTE_MUTATIONS[seed % len(BYTE_MUTATIONS)](data, np.random.default_rng(seed)))
        else:
            mutated = mutate_json(DEFAULT, np.random.default_rng(seed))
            mutated = mutated if isinstance(mutated, dict) else {"walks": mutated}
            try:
                content = {key: value for key, value in mutated.items() if key not in ("id", "generator")}
                case.write_bytes(columns_bytes(content, "fuzz")[0])
            except (ValueError, TypeError, RecursionError, KeyError, AttributeError):
                continue  # a document the writer cannot lay out: nothing to read
        problem = run_cli(["db", "info", str(case)], seconds=20).problem()
        if problem:
            failures.append(f"seed {seed}: {problem}")
    assert not failures, "\n".join(failures[:5])


@pytest.fixture(scope="module")
def x10(tmp_path_factory) -> Path:
    """The default database copied ten times (1,360 walks; ids and subjects made distinct), as columns."""
    document = json.loads(json.dumps(DEFAULT))
    document["walks"] = [{**walk, "id": f"{walk['id']}-{copy}", "subject": f"{walk['subject']}-{copy}"}
                         for copy in range(10) for walk in DEFAULT["walks"]]
    return write_database(document, tmp_path_factory.mktemp("x10") / "x10.npz")


def test_the_header_holds_each_distinct_value_once_and_every_record_is_its_own(x10):
    """The copies' provenances are stored once each (136), not 1,360 times; a record made whole is a
    copy: changing it changes no other walk's record."""
    with zipfile.ZipFile(x10) as archive:
        header = json.loads(archive.read(HEADER))
    tables = header["shared"]["members"]
    assert len(tables["provenance"]) == len(DEFAULT["walks"]) and len(tables["id"]) == 10 * len(DEFAULT["walks"])
    assert len(tables["side"]) == 2 and header["shared"]["walks"] == 10 * len(DEFAULT["walks"])
    database = load_database(x10)
    first, copy = database.document["walks"][0], database.document["walks"][len(DEFAULT["walks"])]
    first["provenance"]["frames"].append(0)
    first["parameters"]["treadmill"] = "changed"
    assert copy["provenance"] == DEFAULT["walks"][0]["provenance"]
    assert copy["parameters"]["treadmill"] == DEFAULT["walks"][0]["parameters"]["treadmill"]
    assert copy["id"] == DEFAULT["walks"][0]["id"] + "-1"
    again = load_database(x10).walks
    assert again.position(DEFAULT["walks"][5]["id"] + "-2") == 2 * len(DEFAULT["walks"]) + 5  # its first look-up


def test_a_walk_of_the_columns_form_is_built_only_when_used(x10):
    """The main job's retrieval reads every walk's parameters, models and labels from the columns;
    only each axis's nearest walk (its record names its side and values) becomes a walk: here of
    the default database copied ten times (1,360 walks), 120 donors blended."""
    database = load_database(x10)
    assert database.walks.built() == 0
    result = retarget(database, LUCY, Hypotheses(step=0.35, spacing=0.04))
    donors = {d["walk"] for axis in result.chosen.values() for d in axis["donors"]}
    assert 1 <= database.walks.built() <= 3 and len(donors) == 120 and len(database.walks) == 10 * len(DEFAULT["walks"])


def test_db_info_reads_both_forms_alike(npz):
    outputs = []
    for path in (DEFAULT_DATABASE, npz):
        outcome = run_cli(["db", "info", str(path)], seconds=30)
        assert outcome.code == 0, outcome.err
        outputs.append([line for line in outcome.out.splitlines() if "id" not in line and str(path) not in line])
    assert outputs[0] == outputs[1] and len(outputs[0]) > 80


def test_db_convert_writes_the_other_form_and_back_to_the_same_bytes(npz, tmp_path):
    """JSON -> .npz -> JSON gives the shipped file's bytes, and .npz -> .npz the same bytes: the
    same walks in either form, from the command line."""
    steps = [(DEFAULT_DATABASE, tmp_path / "d.npz"), (tmp_path / "d.npz", tmp_path / "d.json"),
             (tmp_path / "d.npz", tmp_path / "e.npz")]
    for source, output in steps:
        outcome = run_cli(["db", "convert", str(source), "-o", str(output)], seconds=30)
        assert outcome.code == 0, outcome.err
        assert f"{output}: {len(DEFAULT['walks'])} walks of {source}" in outcome.out
    assert (tmp_path / "d.json").read_bytes() == DEFAULT_DATABASE.read_bytes()
    assert (tmp_path / "e.npz").read_bytes() == (tmp_path / "d.npz").read_bytes() == npz.read_bytes()


def test_db_convert_refuses_a_damaged_database_in_one_line_writing_nothing(npz, tmp_path):
    damaged = tmp_path / "damaged.npz"
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged.write_bytes(bytes(data))
    outcome = run_cli(["db", "convert", str(damaged), "-o", str(tmp_path / "out.json")], seconds=30)
    assert outcome.problem() is None and outcome.code == 2 and "damaged.npz" in outcome.err
    assert not (tmp_path / "out.json").exists()


@pytest.mark.parametrize("command", [["db", "convert", str(DEFAULT_DATABASE)], ["db", "build", str(FIXTURES / "lucy.json")]])
@pytest.mark.parametrize("name", ["walks.txt", "walks"])
def test_a_database_is_written_only_in_a_form_its_suffix_names(command, name, tmp_path):
    """``db convert`` and ``db build`` refuse, before any work, an output whose suffix names neither
    form (it was written as JSON whatever its name): one line naming -o, nothing written."""
    outcome = run_cli([*command, "-o", str(tmp_path / name)], seconds=30)
    assert outcome.problem() is None and outcome.code == 2
    assert outcome.err.startswith(f"gaitexport: error: -o: {name} names no database form") and ".npz" in outcome.err
    assert list(tmp_path.iterdir()) == []
