"""The commands of the ``gaitexport`` command line: each takes its parsed arguments and the output
streams, and returns the exit code.

Units are converted here and only here: the command line speaks centimetres and degrees, the
library metres and radians. A user's mistake raises :class:`GaitExportError`, which the command
line prints as one line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from .errors import GaitExportError
from .units import cm_to_m, deg_to_rad, m_to_cm, rad_to_deg

__all__ = ["db_build", "db_info", "measure", "validate", "walk", "sweep", "inspect", "reproduce", "error_line"]


def error_line(message: str, stream: TextIO) -> int:
    """Print a user's error as the one line of the command line; the exit code 2."""
    print(f"gaitexport: error: {message}", file=stream)
    return 2


PAPER_ASP_ERROR_PCT = 1.36


def _progress(stream: TextIO) -> Callable[[int, int, Path], None]:
    def show(done: int, total: int, path: Path) -> None:
        if stream.isatty():
            filled = int(30 * done / total)
            stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {done}/{total} {path.name[:40]:<40}")
            if done == total:
                stream.write("\n")
            stream.flush()

    return show


def db_build(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .capture.labels import load_label_map
    from .database import build_database, write_database

    label_map = load_label_map(args.labels) if args.labels else None
    if args.bvh_unit is not None and not args.bvh_unit > 0:
        raise GaitExportError("--bvh-unit", "value", f"{args.bvh_unit} is not positive", "give metres per unit > 0")
    document, reports = build_database(
        args.paths,
        name=args.name or args.output.stem,
        label_map=label_map,
        osim=args.osim,
        bvh_unit=args.bvh_unit,
        progress=_progress(err),
    )
    for rejection in document["rejected"]:
        if rejection["side"] is not None:
            where = f"{rejection['side']} cycle, frames {rejection['frames'][0]}-{rejection['frames'][1]}"
            print(f"gaitexport: warning: {rejection['source']}: {where}: {rejection['reason']}", file=err)
    failed = [report for report in reports if report.error]
    if args.strict and failed:
        return error_line(f"{failed[0].error} (--strict: {len(failed)} file(s) failed, nothing written)", err)
    for report in failed:
        print(f"gaitexport: warning: {report.error}", file=err)
    if not document["walks"]:
        return error_line(f"{args.output}: walks: no walk could be built from {len(reports)} file(s); "
                      "see the warnings above, and give walking trials", err)
    path = write_database(document, args.output)
    if not args.quiet:
        for report in reports:
            status = report.error.split(": ", 1)[-1] if report.error else (
                f"{report.walks} walk(s), {report.rejected} cycle(s) rejected")
            print(f"  {report.source}: {status} [{report.licence}]", file=out)
        subjects = len({w["subject"] for w in document["walks"]})
        print(f"{path}: {len(document['walks'])} walks from {subjects} subjects, "
              f"{len(document['rejected'])} rejected; id {document['id'][:16]}", file=out)
        print(_asp_line(document), file=out)
    return 0


def _walk_row(walk: dict) -> dict:
    p = walk["parameters"]
    rms = walk["fit_rms_m"]
    return {
        "id": walk["id"],
        "subject": walk["subject"],
        "side": walk["side"],
        "stance_class": walk["stance_class"],
        "leg_length_cm": m_to_cm(p["leg_length_m"]),
        "leg_length_stated_cm": None if p["leg_length_stated_m"] is None else m_to_cm(p["leg_length_stated_m"]),
        "step_cm": m_to_cm(p["step_m"]),
        "spacing_cm": m_to_cm(p["spacing_m"]),
        "stance_height_cm": m_to_cm(p["stance_height_m"]),
        "hip_deg": rad_to_deg(p["hip_rad"]),
        "knee_deg": rad_to_deg(p["knee_rad"]),
        "speed_m_s": p["speed_m_s"],
        "fit_rms_cm": {axis: m_to_cm(rms[axis]) for axis in ("x", "y", "z", "mean")},
        "source": walk["provenance"]["source"],
    }


def db_info(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .database import load_database

    database = load_database(args.database)
    document = database.document
    rows = [_walk_row(walk) for walk in document["walks"]]
    asp = document["average_speed_profile"]
    asp_error = asp["fits"][asp["basis"]]["error_pct"]
    if args.json:
        summary = {
            "id": document["id"],
            "name": document["name"],
            "walks": rows,
            "rejected": [{"source": r["source"], "reason": r["reason"]} for r in document["rejected"]],
            "asp_error_pct": asp_error,
            "asp_basis": asp["basis"],
            "asp_error_pct_by_basis": {b: f["error_pct"] for b, f in asp["fits"].items()},
        }
        json.dump(summary, out, indent=1)
        out.write("\n")
        return 0
    header = (f"{'walk':<22} {'subject':<12} {'side':<5} {'stance':<12} {'leg':>6} {'stated':>6} {'step':>6} "
              f"{'spacing':>7} {'height':>6} {'hip':>6} {'knee':>6} {'speed':>5} {'fit rms':>7}")
    print(f"database {document['name']} ({database.path}), id {document['id']}", file=out)
    print(header, file=out)
    print(f"{'':<22} {'':<12} {'':<5} {'':<12} {'cm':>6} {'cm':>6} {'cm':>6} {'cm':>7} {'cm':>6} {'deg':>6} "
          f"{'deg':>6} {'m/s':>5} {'cm':>7}", file=out)
    for r in rows:
        stated = "-" if r["leg_length_stated_cm"] is None else f"{r['leg_length_stated_cm']:.1f}"
        print(f"{r['id']:<22} {r['subject'][:12]:<12} {r['side']:<5} {r['stance_class']:<12} {r['leg_length_cm']:6.1f} "
              f"{stated:>6} {r['step_cm']:6.1f} {r['spacing_cm']:7.1f} {r['stance_height_cm']:6.1f} {r['hip_deg']:6.1f} "
              f"{r['knee_deg']:6.1f} {r['speed_m_s']:5.2f} {r['fit_rms_cm']['mean']:7.2f}", file=out)
    n = len(rows)
    mean_rms = {axis: sum(r["fit_rms_cm"][axis] for r in rows) / n for axis in ("x", "y", "z", "mean")}
    print(f"{n} walks from {len({r['subject'] for r in rows})} subjects; {len(document['rejected'])} rejected "
          f"cycles or files", file=out)
    print(f"fit RMS (cm): x {mean_rms['x']:.2f}, y {mean_rms['y']:.2f}, z {mean_rms['z']:.2f}, "
          f"mean {mean_rms['mean']:.2f}", file=out)
    print(_asp_line(document), file=out)
    return 0


def _asp_line(document: dict) -> str:
    asp = document["average_speed_profile"]
    fits = ", ".join(f"{basis} {fit['error_pct']:.2f} %" for basis, fit in asp["fits"].items())
    return f"average speed profile error: {fits} (paper: < {PAPER_ASP_ERROR_PCT} %); timing uses {asp['basis']}"


def validate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .database import load_database
    from .validate import PAPER, validate

    database = load_database(args.db)
    validation = validate(database, args.loso, args.placement, args.blend)
    table = validation.table()
    example = validation.example()
    axes = ("x", "y", "z")
    if args.json:
        json.dump({"mode": validation.mode, "database": database.id, "walks": len(validation.walks),
                   "mean_cm": table["mean_cm"]["mean"], "per_axis_cm": {a: table["mean_cm"][a] for a in axes},
                   "sd_cm": table["sd_cm"]["mean"], "sd_per_axis_cm": {a: table["sd_cm"][a] for a in axes},
                   "example": {"walk": example.walk, "per_axis_cm": dict(zip(axes, m_to_cm(example.rms).tolist())),
                               "mean_cm": m_to_cm(example.mean)},
                   "blend": args.blend, "placement": args.placement}, out, indent=1)
        out.write("\n")
        return 0
    print(f"{validation.mode} validation of database {database.name} ({len(validation.walks)} walks; "
          f"blend {args.blend}, placement {args.placement}); RMS error (cm), paper eq. 2", file=out)
    header = f"{'':<28} {'x-axis':>7} {'y-axis':>7} {'z-axis':>7} {'mean':>7}"
    rows = [
        (f"example walk {example.walk}", [*m_to_cm(example.rms), m_to_cm(example.mean)]),
        ("  paper's example", [PAPER["example_cm"][k] for k in (*axes, "mean")]),
        ("mean over the database", [table["mean_cm"][k] for k in (*axes, "mean")]),
        ("  paper", [PAPER["mean_cm"][k] for k in (*axes, "mean")]),
        ("SD over the database", [table["sd_cm"][k] for k in (*axes, "mean")]),
        ("  paper", [PAPER["sd_cm"][k] for k in (*axes, "mean")]),
    ]
    print(header, file=out)
    for label, values in rows:
        print(f"{label:<28} " + " ".join(f"{v:7.2f}" for v in values), file=out)
    return 0


def _target_of(inputs: list[Path], units: str):
    from .measure import MESH_SUFFIXES
    from .targets import TargetOptions, load_target

    if len(inputs) == 1:
        return load_target(inputs[0], TargetOptions(units=units))
    if not all(p.suffix.lower() in MESH_SUFFIXES for p in inputs):
        raise GaitExportError(", ".join(map(str, inputs)), "INPUT", "several inputs must all be bone mesh files",
                              "give one scene or descriptor, or .obj/.stl/.ply files named after their bones")
    return load_target(None, TargetOptions(meshes={p.stem: p for p in inputs}, units=units))


def _with_stance(target, text: str | None):
    """The target with the rest stance of a ``--stance HIP/KNEE`` option (degrees), if given."""
    if text is None:
        return target
    hip, _, knee = text.partition("/")
    try:
        angles = deg_to_rad(float(hip)), deg_to_rad(float(knee))
        if not all(map(math.isfinite, angles)):
            raise ValueError
    except ValueError:
        raise GaitExportError("--stance", text, "is not HIP/KNEE in degrees", "write e.g. --stance 17.14/-31.62") from None
    return dataclasses.replace(target, skeleton=target.skeleton.with_rest(*angles))


def _metres(centimetres: float | None) -> float | None:
    """An optional length option, cm -> m."""
    return None if centimetres is None else cm_to_m(centimetres)


def _report(walk, record: dict, outputs: list[Path], notes: list[str]) -> dict:
    chosen = {}
    for axis, c in record["chosen"].items():
        chosen[axis] = {k: v for k, v in c.items() if k != "blend"}
        if "blend" in c:  # the full list is in the record; the report says how many and the nearest's weight
            chosen[axis].update(blended_walks=len(c["blend"]), weight=c["blend"][0]["weight"])
    return {
        "outputs": [str(p) for p in outputs],
        "ik_max_error_mm": record["metrics"]["ik_max_error_mm"],
        "reach_margin_cm": record["metrics"]["reach_margin_cm"],
        "chosen": chosen,
        "corrections": record["corrections"],
        "database": {"id": record["database"]["id"], "name": record["database"]["name"],
                     "walks": record["database"]["walks"]},
        "target": {**walk.target.summary(), "landmarks": None},
        "hypotheses": record["hypotheses"],
        "timing": record["timing"],
        "notes": notes,
    }


def _print_report(report: dict, out: TextIO) -> None:
    target, h = report["target"], report["hypotheses"]
    print(f"target   {target['name']} from {target['source']}: femur {target['femur_cm']['left']:.2f}/"
          f"{target['femur_cm']['right']:.2f} cm, tibia {target['tibia_cm']['left']:.2f}/{target['tibia_cm']['right']:.2f} cm, "
          f"hip spacing {target['hip_spacing_cm']:.2f} cm, rest stance {target['rest_stance_deg']['hip']:.2f} / "
          f"{target['rest_stance_deg']['knee']:.2f} deg", file=out)
    for default in target["defaults"]:
        print(f"         default: {default}", file=out)
    print(f"database {report['database']['name']} ({report['database']['walks']} walks), id {report['database']['id'][:16]}",
          file=out)
    print(f"walk     step {h['step_cm']:.1f} cm, spacing {h['spacing_cm']:.1f} cm, stance height "
          f"{h['stance_height_cm']:.1f} cm, speed {h['speed_m_s']:.2f} m/s, cycle {report['timing']['duration_s']:.3f} s "
          f"({report['timing']['how']})", file=out)
    for note in report["notes"]:
        print(f"         {note}", file=out)
    for axis, c in report["chosen"].items():
        blend = f"blend of {c['blended_walks']} walks, nearest " if "blended_walks" in c else ""
        weight = f", weight {c['weight']:.3f}" if "weight" in c else ""
        print(f"chosen   {axis}: {blend}{c['walk']} (subject {c['subject']}, {c['stance_class']} stance), "
              f"{m_to_cm(c['distance_m']):.2f} cm from the hypothesis{weight}", file=out)
    k = report["corrections"]
    print(f"corrected step x{k['step_scale']:.4f}, spacing {m_to_cm(k['spacing_shift_m']):+.2f} cm, "
          f"stance {m_to_cm(k['stance_shift_m']):+.2f} cm", file=out)
    print(f"solved   IK max error {report['ik_max_error_mm']:.4f} mm, reach margin {report['reach_margin_cm']:.2f} cm",
          file=out)
    for path in report["outputs"]:
        print(f"wrote    {path}", file=out)


def walk(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """The main job: measure or read the target, run the pipeline, write the assets, report."""
    from .database import load_database
    from .export import check_output, output_prefix
    from .pipeline import RunSettings, run
    from .retarget import Hypotheses, default_step_spacing

    formats = _formats(args.format)
    prefix = output_prefix(args.output, f"{args.inputs[0].stem}_walk", formats)
    check_output(prefix, formats)
    target = _target(args, err)
    database = load_database(args.db)
    notes = []
    step, spacing = default_step_spacing(database, target.skeleton)
    if args.step is None or args.spacing is None:
        notes.append(f"default {'step ' if args.step is None else ''}{'spacing ' if args.spacing is None else ''}"
                     "from the database's median per leg length")
    hypotheses = Hypotheses(
        step=step if args.step is None else cm_to_m(args.step),
        spacing=spacing if args.spacing is None else cm_to_m(args.spacing),
        stance_height=_metres(args.stance_height),
        speed=args.speed,
    )
    done = run(database, target, hypotheses, RunSettings(fps=args.fps, cycles=args.cycles, blend=args.blend, loop=args.loop),
               prefix, formats)
    report = _report(done.walk, done.record, done.outputs, notes)
    report["feet"] = done.feet
    if args.json:
        json.dump(report, out, indent=1)
        out.write("\n")
    elif not args.quiet:
        _print_report(report, out)
        _print_feet(done.feet, out)
    return 0


def _print_feet(feet: dict, out: TextIO) -> None:
    """The feet's figures of the animation written (:func:`gaitexport.pipeline.feet_of_animation`)."""
    for side in ("left", "right"):
        f = feet[side]
        print(f"feet     {side}: stance drift {f['stance_drift_mm']:.2f} mm, sole gap in single support "
              f"{f['sole_gap_mm']:.2f} mm, toe clearance in swing {f['toe_clearance_cm']:.2f} cm", file=out)
    print(f"feet     deepest below the ground {feet['max_penetration_mm']:.2f} mm", file=out)


def _formats(text: str) -> list[str]:
    """The formats of a ``--format`` option, lower case, each once."""
    return list(dict.fromkeys(f.strip().lower() for f in text.split(",") if f.strip()))


def _target(args: argparse.Namespace, err: TextIO):
    """The target of the inputs with the ``--stance`` option applied; its warnings printed."""
    target, warnings = _target_of(args.inputs, args.units)
    for warning in warnings:
        print(f"gaitexport: warning: {warning}", file=err)
    return _with_stance(target, args.stance)


def sweep(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .database import load_database
    from .export import check_output, output_prefix
    from .pipeline import RunSettings
    from .sweep import parse_range, run_sweep, write_sweep_csv, write_sweep_png
    from .writing import write_set

    steps = [cm_to_m(value) for value in parse_range(args.step, "step")]
    spacings = [cm_to_m(value) for value in parse_range(args.spacing, "spacing")]
    prefix = output_prefix(args.output, f"{args.inputs[0].stem}_sweep", ["csv", "png"])
    check_output(prefix, [])
    if args.jobs is not None and args.jobs < 1:
        raise GaitExportError("-", "jobs", f"{args.jobs} is not positive", "give 1 or more")
    target = _target(args, err)
    load_database(args.db)  # a bad database is the user's error here, not the workers'
    settings = RunSettings(fps=args.fps)
    settings.check()
    stance_height = _metres(args.stance_height)

    def progress(done: int, total: int) -> None:
        if not args.quiet and err.isatty():
            err.write(f"\r{done}/{total} hypotheses")
            err.write("\n" if done == total else "")
            err.flush()

    outcomes = run_sweep(target, steps, spacings, str(args.db) if args.db else None, settings, stance_height,
                         args.jobs, progress)
    table, plot = write_set(prefix.parent, prefix.name, lambda new: [
        write_sweep_csv(outcomes, new / f"{prefix.name}.csv"),
        write_sweep_png(outcomes, target.skeleton.name, new / f"{prefix.name}.png")])
    if not args.quiet:
        feasible = sum(o.feasible for o in outcomes)
        print(f"{len(outcomes)} hypotheses for {target.skeleton.name}: {feasible} feasible", file=out)
        for o in outcomes:
            status = "feasible" if o.feasible else f"infeasible: {o.reason}"
            print(f"  step {o.step_cm:5.1f} cm, spacing {o.spacing_cm:4.1f} cm: {status}", file=out)
        print(f"wrote    {table}\nwrote    {plot}", file=out)
    return 0


def inspect(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .export import read_record

    record, _ = read_record(args.asset)
    json.dump(record, out, indent=1, sort_keys=True)
    out.write("\n")
    return 0


def reproduce(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .database import load_database
    from .export import output_prefix, read_record, write_assets
    from .pipeline import REPRODUCE_TOLERANCE, record_of, rerun

    record, archived = read_record(args.asset)
    database = load_database(args.db)
    walk, difference = rerun(record, archived, database, args.asset)
    formats = _formats(args.format)
    outputs = write_assets(walk, record_of(walk, database), output_prefix(args.output, args.asset.stem, formats), formats)
    print(f"reproduced {args.asset}: joint angles equal to the archived ones within {difference:.2g} rad "
          f"(tolerance {REPRODUCE_TOLERANCE:g})", file=out)
    for path in outputs:
        print(f"wrote    {path}", file=out)
    return 0


def _mesh_roles(values: list[str]) -> dict[str, Path]:
    roles = {}
    for value in values:
        role, equals, path = value.partition("=")
        if not equals or not role or not path:
            raise GaitExportError("--mesh", value, "is not ROLE=PATH", "write e.g. --mesh femur_l=left_femur.stl")
        roles[role] = Path(path)
    return roles


def measure(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .descriptor import write_descriptor
    from .targets import TargetOptions, load_target

    options = TargetOptions(_mesh_roles(args.mesh), args.units, args.up, args.forward, args.name)
    target, warnings = load_target(args.input, options)
    for warning in warnings:
        print(f"gaitexport: warning: {warning}", file=err)
    if args.output is not None:
        write_descriptor(target, args.output)
    summary = target.summary()
    if args.json:
        json.dump(summary, out, indent=1)
        out.write("\n")
    else:
        _print_target(summary, out)
        if args.output is not None:
            print(f"written: {args.output}", file=out)
    return 0


def _print_target(summary: dict, out: TextIO) -> None:
    femur, tibia, stance = summary["femur_cm"], summary["tibia_cm"], summary["rest_stance_deg"]
    print(f"{summary['name']} (from {summary['source']})", file=out)
    print(f"  femur        left {femur['left']:6.2f} cm   right {femur['right']:6.2f} cm", file=out)
    print(f"  tibia        left {tibia['left']:6.2f} cm   right {tibia['right']:6.2f} cm", file=out)
    print(f"  hip spacing  {summary['hip_spacing_cm']:6.2f} cm", file=out)
    print(f"  rest stance  hip {stance['hip']:6.2f} deg   knee {stance['knee']:6.2f} deg", file=out)
    for default in summary["defaults"]:
        print(f"  default: {default}", file=out)
    if summary["notes"]:
        print(f"  notes: {summary['notes']}", file=out)


