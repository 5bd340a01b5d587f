"""The ``gaitexport`` command line: argument parsing and dispatch (the commands are in
:mod:`gaitexport.cli.commands`).

A user's mistake (a :class:`GaitExportError`) prints one line on stderr and exits 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from .. import __version__
from ..capture import READERS
from ..errors import GaitExportError
from ..export import DEFAULT_FORMATS, FORMATS
from ..io import signals
from ..method.arms import ARMS
from ..method.choice import DEFAULT_BLEND
from ..targets import TARGET_READERS
from . import commands

__all__ = ["main"]


def _error(message: str, stream: TextIO | None = None) -> int:
    return commands.error_line(message, stream or sys.stderr)


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so that main() returns the exit code."""

    def error(self, message: str) -> None:  # type: ignore[override]
        command = self.prog.removeprefix("gaitexport").strip()  # "db build": which command's usage
        raise _UsageError(f"{command}: {message}" if command else message)


class _UsageError(Exception):
    pass


SUBCOMMANDS = ("db", "measure", "validate", "inspect", "reproduce", "sweep")


def _target_options(parser: argparse.ArgumentParser, ranges: bool = False) -> None:
    """The options the main job and the sweep share: the skeleton, its stance, the database (``ranges``:
    the sweep's stances, each option a range or a list)."""
    parser.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                        help=_inputs_help())
    stance = parser.add_mutually_exclusive_group()
    if ranges:
        stance.add_argument("--stance", help="rest stances HIP/KNEE in degrees: one (17.14/-31.62), a list "
                            "(10/-20,20/-40) or ranges of as many values (10:30:10/-20:-60:-20) (default: the target's)")
        stance.add_argument("--stance-height", help="pelvis-to-ankle heights at the reference stance, cm: "
                            "START:STOP:STEP, a list or one value")
    else:
        stance.add_argument("--stance", help="rest stance HIP/KNEE in degrees, e.g. 17.14/-31.62 (default: the target's)")
        stance.add_argument("--stance-height", type=float, help="pelvis-to-ankle height at the reference stance, cm")
    parser.add_argument("--db", type=Path, help="walk database (default: the embedded one)")
    parser.add_argument("--units", default="m", choices=["m", "cm", "mm"], help="unit of .obj/.stl/.ply bones")
    parser.add_argument("--joints", type=Path, help="a rigged character's joint map (JSON: role -> joint name)")
    parser.add_argument("--fps", type=float, default=24.0, help="frames per second (default 24)")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="also print how long each stage took")


def _inputs_help() -> str:
    """The INPUT help: the target readers' table, suffixes of one kind together."""
    kinds: dict[str, list[str]] = {}
    for suffix, row in TARGET_READERS.items():
        kinds.setdefault(row.description, []).append(suffix)
    listed = "; ".join(f"{'/'.join(suffixes)}: {what}" for what, suffixes in kinds.items())
    return f"the target, {listed} (several mesh files may be given, one per bone)"


def _formats_help() -> str:
    """The ``--format`` help: the formats of the writers' table, and the default."""
    listed = "; ".join(f"{name} ({row.description})" for name, row in FORMATS.items())
    return f"comma-separated formats to write, of: {listed} (default {','.join(DEFAULT_FORMATS)})"


def _job_parser() -> _Parser:
    parser = _Parser(
        prog="gaitexport",
        description="Generate a plausible walk for a skeleton and write it as assets. "
        f"Other commands: {', '.join(SUBCOMMANDS)} (gaitexport COMMAND --help).",
    )
    parser.add_argument("--version", action="version", version=f"gaitexport {__version__}")
    _target_options(parser)
    parser.add_argument("--step", type=float, help="step length, cm (default: from the database for this leg)")
    parser.add_argument("--spacing", type=float, help="foot spacing, cm (default: from the database for this leg)")
    parser.add_argument("--speed", type=float, help="walking speed, m/s (default: dynamic similarity)")
    parser.add_argument("-o", "--output", help="output path prefix, or folder/ (default: INPUT's stem + _walk)")
    parser.add_argument("--format", default=",".join(DEFAULT_FORMATS), help=_formats_help())
    parser.add_argument("--cycles", type=int, default=1, help="gait cycles to generate (default 1)")
    parser.add_argument("--loop", action="store_true", help="one loopable cycle in place (the root's travel removed), for game engines")
    parser.add_argument("--blend", type=int, default=DEFAULT_BLEND,
                        help=f"walks blended per axis (default {DEFAULT_BLEND}; 1: the paper's nearest walk)")
    parser.add_argument("--arms", choices=ARMS, default=ARMS[0],
                        help="a rigged character's arms: swing (opposite the legs, the trunk turning against the "
                             "pelvis; the default) or none (as they are in its bind pose)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    return parser


def _main_job_options() -> str:
    """The main job's options as its own help prints them, for the top-level help."""
    text = _job_parser().format_help()
    return "the main job, " + text[text.index("usage: ") + len("usage: "):]


def _executor_options(parser: argparse.ArgumentParser) -> None:
    """Where a command's work runs: local processes (``--jobs``), or a Dask cluster."""
    parser.add_argument("--jobs", type=int, help="parallel workers (default: the number of cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster of this scheduler "
                        '(tcp://host:8786; pip install "gaitexport[dask]")')
    parser.add_argument("--dask", action="store_true", help="run on a local Dask cluster of --jobs workers")


def _parser() -> _Parser:
    parser = _Parser(
        prog="gaitexport",
        description="Plausible bipedal walks for any skeleton from a database of real motion capture. "
        "The main job: gaitexport INPUT [--step CM] [--spacing CM] [options], whose options follow the "
        "commands; the commands do the rest (gaitexport COMMAND --help).",
        epilog=_main_job_options(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"gaitexport {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    db = commands.add_parser("db", help="build and inspect walk databases").add_subparsers(
        dest="db_command", required=True, parser_class=_Parser
    )
    build = db.add_parser("build", help=f"build a walk database from captures ({', '.join(READERS)})")
    build.add_argument("paths", nargs="+", type=Path, help="capture files or folders (searched recursively): "
                       + "; ".join(f"{suffix} {row.description}" for suffix, row in READERS.items()))
    build.add_argument("-o", "--output", type=Path, required=True, help="database file to write: .json, or .npz (the columns form, for thousands of walks)")
    build.add_argument("--name", help="the database's name (default: the output's stem)")
    build.add_argument("--labels", type=Path, help="a label map JSON file for this protocol's markers")
    build.add_argument("--osim", type=Path, help="OpenSim model for .mot files (default: the .osim beside them)")
    build.add_argument("--bvh-unit", type=float, help="metres per BVH unit (default: inferred from leg length)")
    build.add_argument("--strict", action="store_true",
                       help="fail, writing nothing, when any file cannot be read (default: list it as rejected)")
    build.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    _executor_options(build)
    info = db.add_parser("info", help="list the walks of a database (default: the embedded one)")
    info.add_argument("database", nargs="?", type=Path, help="database file (default: the embedded one)")
    info.add_argument("--json", action="store_true", help="print JSON for other tools")
    convert = db.add_parser("convert", help="write a database in the other form (.json <-> .npz), the same walks")
    convert.add_argument("database", type=Path, help="database file (.json or .npz)")
    convert.add_argument("-o", "--output", type=Path, required=True,
                         help="database file to write: .json, or .npz (the columns form, for thousands of walks)")
    convert.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    validate = commands.add_parser("validate", help="the paper's self-coherent validation (and leave-one-subject-out, "
                                   "or another database's walks rebuilt from this one)")
    validate.add_argument("--db", type=Path, help="database file (default: the embedded one); with --test, the reference")
    validate.add_argument("--test", type=Path, metavar="FILE",
                          help="rebuild each walk of this database (your own captures, from db build) from --db, "
                          "without --db's walks of a subject of the same name")
    validate.add_argument("--loso", action="store_true", help="rebuild each subject's walks without that subject")
    validate.add_argument("--lowo", action="store_true", help="rebuild each walk without it (its other cycles stay)")
    validate.add_argument("--blend", type=int, default=DEFAULT_BLEND,
                          help=f"walks blended per axis (default {DEFAULT_BLEND}; 1: the paper's nearest walk)")
    validate.add_argument("--placement", choices=["segments", "cycle"], default="segments",
                          help="how the average speed profile places the ankle (default segments)")
    validate.add_argument("--no-plan", action="store_true",
                          help="skip the walks' contact plans: no duration at the measured speed nor angles "
                          "(about 1.7 times faster, for thousands of walks)")
    validate.add_argument("--fore-aft", action="store_true",
                          help="place each loop fore and aft, and time its point 2, from the speed (a ridge regression "
                          "fitted over the walks it is rebuilt from; default: as the x walks' blend has them)")
    validate.add_argument("--json", action="store_true", help="print JSON for other tools")
    _executor_options(validate)
    sweep = commands.add_parser("sweep", help="score a grid of step x spacing (x stance) hypotheses, streamed to a table")
    _target_options(sweep, ranges=True)
    sweep.add_argument("--step", required=True, help="steps, cm: START:STOP:STEP, a list or one value")
    sweep.add_argument("--spacing", required=True, help="spacings, cm: START:STOP:STEP, a list or one value")
    sweep.add_argument("-o", "--output", help="output prefix for .csv, .png (and .parquet with pyarrow; "
                       "default: INPUT's stem + _sweep)")
    _executor_options(sweep)
    sweep.add_argument("--resume", action="store_true", help="keep the rows already in the table, make the others")
    sweep.add_argument("--top", type=int, default=0, metavar="K",
                       help="write the assets of the K best hypotheses (least internal work per metre)")
    inspect = commands.add_parser("inspect", help="print the hypothesis record of an asset")
    inspect.add_argument("asset", type=Path)
    reproduce = commands.add_parser("reproduce", help="rerun an asset's record and check the angles match")
    reproduce.add_argument("asset", type=Path)
    reproduce.add_argument("-o", "--output", required=True, help="output path prefix, or folder/")
    reproduce.add_argument("--db", type=Path, help="the database the asset cites (default: the embedded one)")
    reproduce.add_argument("--format", default=",".join(DEFAULT_FORMATS), help=_formats_help())
    measure = commands.add_parser("measure", help="measure a target skeleton from bone meshes (or show a descriptor's)")
    measure.add_argument("input", nargs="?", type=Path, help="a .glb/.gltf scene, one mesh file, or a descriptor .json")
    measure.add_argument("--mesh", action="append", default=[], metavar="ROLE=PATH",
                         help="a bone's mesh file (roles: pelvis, femur_l, femur_r, tibia_l, tibia_r); repeatable")
    measure.add_argument("--units", default="m", choices=["m", "cm", "mm"], help="unit of .obj/.stl/.ply files (default m)")
    measure.add_argument("--up", help="the scene's up axis (x, y, z, -x...; default y for glTF, z otherwise)")
    measure.add_argument("--forward", help="the scene's forward axis (default z for glTF, -y otherwise)")
    measure.add_argument("--name", default="", help="the skeleton's name (default: the input's stem)")
    measure.add_argument("--joints", type=Path, help="a rigged character's joint map (JSON: role -> joint name)")
    measure.add_argument("--json", action="store_true", help="print JSON for other tools")
    measure.add_argument("-o", "--output", type=Path, help="write the skeleton as a descriptor (.json, centimetres)")
    return parser


_COMMANDS = {("db", "build"): commands.db_build, ("db", "info"): commands.db_info, ("db", "convert"): commands.db_convert,
             ("measure", None): commands.measure, ("validate", None): commands.validate,
             ("inspect", None): commands.inspect, ("reproduce", None): commands.reproduce,
             ("sweep", None): commands.sweep}


FIELD_OPTIONS: dict[str, str] = {
    "step": "--step", "spacing": "--spacing", "stance_height": "--stance-height", "rest_stance": "--stance",
    "speed": "--speed", "fps": "--fps", "cycles": "--cycles", "blend": "--blend", "format": "--format",
    "jobs": "--jobs", "top": "--top", "scheduler": "--scheduler", "bvh_unit": "--bvh-unit", "output": "-o",
    "units": "--units", "up": "--up", "forward": "--forward", "meshes": "--mesh", "joints": "--joints", "arms": "--arms",
}
"""The library's field names -> the command line's options: an error about a field that no file holds
(its source is ``"-"``) is printed under the option that sets it."""


def _message(error: GaitExportError) -> str:
    """The one line of a user's error, naming the option that sets its field when no file holds it."""
    option = FIELD_OPTIONS.get(error.field) if error.source in ("-", "") else None
    return f"{option}: {error.problem}; {error.remedy}" if option else error.one_line()


def _guarded(job: Callable[[], int], err: TextIO) -> int:
    """Run a command: a user's error is one line and exit 2, and so is a third-party module missing
    from this Python (an install without its dependencies); Ctrl-C and SIGTERM one line and exit 130
    and 143, after the writes in progress were undone (:mod:`gaitexport.io.signals`: a signal a library
    swallowed stops the run all the same, before it writes or reports success); anything else keeps its
    traceback."""
    restore = signals.install()
    try:
        code = job()
        if code == 0:
            signals.raise_received()
        return code
    except BaseException as exc:  # dispatched by _failed, which raises again what is not a user's
        return _failed(exc, err)
    finally:
        restore()


def _failed(exc: BaseException, err: TextIO) -> int:
    """The exit code of a command that raised ``exc`` (its one line printed), or ``exc`` raised again."""
    signum = signals.stopped_by(exc)
    if signum is not None:
        return commands.stopped(signum, err)
    if isinstance(exc, GaitExportError):
        return _error(_message(exc), err)
    if isinstance(exc, ModuleNotFoundError) and exc.name and exc.name.split(".")[0] != __package__.split(".")[0]:
        return _error(f"the Python module {exc.name} is not installed here; reinstall gaitexport with its "
                      "dependencies (pip install gaitexport, or pip install . in its folder)", err)
    if isinstance(exc, BrokenPipeError):  # the reader of our output went away (| head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    raise exc  # a bug (one of our own modules missing included), with its traceback


def main(argv: Sequence[str] | None = None, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).
    out, err : text streams, optional
        Where to print (default: stdout, stderr).

    Returns
    -------
    int
        0 on success, 2 on a user's error, 130 after Ctrl-C, 143 after SIGTERM (nothing written then).
    """
    out = out or sys.stdout
    err = err or sys.stderr
    argv = list(sys.argv[1:] if argv is None else argv)
    main_job = bool(argv) and argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help", "--version")
    parser = _job_parser() if main_job else _parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        parser.print_usage(err)
        return _error(str(exc), err)
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    command = commands.walk if main_job else _COMMANDS[(args.command, getattr(args, "db_command", None))]
    return _guarded(lambda: command(args, out, err), err)
