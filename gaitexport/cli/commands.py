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
import os
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from ..errors import GaitExportError
from ..units import cm_to_m, deg_to_rad, m_to_cm, rad_to_deg

__all__ = ["db_build", "db_info", "measure", "validate", "walk", "sweep", "inspect", "reproduce", "error_line",
           "stopped"]


def error_line(message: str, stream: TextIO) -> int:
    """Print a user's error as the one line of the command line; the exit code 2."""
    print(f"gaitexport: error: {message}", file=stream)
    return 2


def stopped(signum: int, stream: TextIO) -> int:
    """Print the one line of a run stopped by ``signum`` (nothing was written); its exit code, 130 or 143."""
    from ..io import signals

    error_line(signals.MESSAGES[signum], stream)
    signals.forget()
    return signals.exit_code(signum)


PAPER_ASP_ERROR_PCT = 1.36


def _progress(stream: TextIO, quiet: bool) -> Callable[[int, int, Path], None]:
    """A tqdm bar on ``stream`` for ``db build`` (files read, their rate, the time left, the file
    being read); silent when quiet or not a terminal."""
    from tqdm import tqdm

    bar = tqdm(total=0, unit="files", file=stream, disable=quiet or not stream.isatty(), dynamic_ncols=True)

    def show(done: int, total: int, path: Path) -> None:
        bar.total = total
        bar.set_postfix_str(path.name[:40], refresh=False)
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return show


def _check_jobs(args: argparse.Namespace) -> None:
    if args.jobs is not None and args.jobs < 1:
        raise GaitExportError("-", "jobs", f"{args.jobs} is not positive", "give 1 or more")


def _executor(args: argparse.Namespace):
    """The executor of the ``--jobs``, ``--scheduler`` and ``--dask`` options (default: local processes, one per core)."""
    from ..executors import make_executor

    _check_jobs(args)
    return make_executor(args.scheduler, args.dask, args.jobs)


def db_build(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..capture.labels import load_label_map
    from ..database.build import build_database
    from ..database.document import check_output_form, write_database

    check_output_form(args.output)  # before the work, not after it
    label_map = load_label_map(args.labels) if args.labels else None
    document, reports = build_database(
        args.paths,
        name=args.name or args.output.stem,
        label_map=label_map,
        osim=args.osim,
        bvh_unit=args.bvh_unit,
        progress=_progress(err, args.quiet),
        executor=_executor(args),
    )
    warned = {}
    for walk in document["walks"]:
        for warning in walk["warnings"]:
            warned.setdefault((walk["provenance"]["source"], warning), []).append(walk["id"])
    for (source, warning), walks in warned.items():
        print(f"gaitexport: warning: {source}: {len(walks)} walk(s) kept: {warning}", file=err)
    for rejection in document["rejected"]:
        if rejection["side"] is not None:
            first, last = rejection["frames"]
            where = f"{rejection['side']} cycle, " + (f"frames {first}-{last}" if last != first else
                                                     f"the whole loop from frame {first} back to it")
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
        print(_class_line(document["walks"]), file=out)
        print(_asp_line(document), file=out)
    return 0


def db_convert(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..database.document import check_output_form, load_database, whole_document, write_database

    check_output_form(args.output)
    database = load_database(args.database)
    document = whole_document(database)
    path = write_database(document, args.output)
    if not args.quiet:
        print(f"{path}: {len(document['walks'])} walks of {database.path}, id {document['id'][:16]}", file=out)
    return 0


def _class_line(walks: list[dict]) -> str:
    """Walks and subjects per stance class, and how many have measured timing."""
    from ..database.build import STANCE_CLASSES

    parts = []
    for name in STANCE_CLASSES:
        members = [w for w in walks if w["stance_class"] == name]
        timed = sum(w["timing"]["how"] == "measured" for w in members)
        parts.append(f"{name} {len(members)} ({len({w['subject'] for w in members})} subjects, {timed} timed)")
    return "stance classes (the knee's least flexion through mid-stance): " + ", ".join(parts)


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
        "timing": walk["timing"]["how"],
        "asymmetry_pct": {segment: 100.0 * value for segment, value in walk["asymmetry"].items()},
        "warnings": walk["warnings"],
        "fit_rms_cm": {axis: m_to_cm(rms[axis]) for axis in ("x", "y", "z", "mean")},
        "source": walk["provenance"]["source"],
    }


def db_info(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..database.build import STANCE_CLASSES
    from ..database.document import load_database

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
            "stance_classes": {name: sum(r["stance_class"] == name for r in rows) for name in STANCE_CLASSES},
        }
        json.dump(summary, out, indent=1)
        out.write("\n")
        return 0
    header = (f"{'walk':<22} {'subject':<12} {'side':<5} {'stance':<12} {'leg':>6} {'stated':>6} {'step':>6} "
              f"{'spacing':>7} {'height':>6} {'hip':>6} {'knee':>6} {'speed':>5} {'timing':>8} {'fit rms':>7}")
    print(f"database {document['name']} ({database.path}), id {document['id']}", file=out)
    print(header, file=out)
    print(f"{'':<22} {'':<12} {'':<5} {'':<12} {'cm':>6} {'cm':>6} {'cm':>6} {'cm':>7} {'cm':>6} {'deg':>6} "
          f"{'deg':>6} {'m/s':>5} {'':>8} {'cm':>7}", file=out)
    for r in rows:
        stated = "-" if r["leg_length_stated_cm"] is None else f"{r['leg_length_stated_cm']:.1f}"
        print(f"{r['id']:<22} {r['subject'][:12]:<12} {r['side']:<5} {r['stance_class']:<12} {r['leg_length_cm']:6.1f} "
              f"{stated:>6} {r['step_cm']:6.1f} {r['spacing_cm']:7.1f} {r['stance_height_cm']:6.1f} {r['hip_deg']:6.1f} "
              f"{r['knee_deg']:6.1f} {r['speed_m_s']:5.2f} {r['timing']:>8} {r['fit_rms_cm']['mean']:7.2f}", file=out)
    n = len(rows)
    mean_rms = {axis: sum(r["fit_rms_cm"][axis] for r in rows) / n for axis in ("x", "y", "z", "mean")}
    print(f"{n} walks from {len({r['subject'] for r in rows})} subjects; {len(document['rejected'])} rejected "
          f"cycles or files", file=out)
    print(_class_line(document["walks"]), file=out)
    print(f"fit RMS (cm): x {mean_rms['x']:.2f}, y {mean_rms['y']:.2f}, z {mean_rms['z']:.2f}, "
          f"mean {mean_rms['mean']:.2f}", file=out)
    print(_asp_line(document), file=out)
    return 0


def _asp_line(document: dict) -> str:
    asp = document["average_speed_profile"]
    fits = ", ".join(f"{basis} {fit['error_pct']:.2f} %" for basis, fit in asp["fits"].items())
    return f"average speed profile error: {fits} (paper: < {PAPER_ASP_ERROR_PCT} %); timing uses {asp['basis']}"


def validate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..database.document import load_database
    from ..studies.validate import validate

    database = load_database(args.db)
    test = None if args.test is None else load_database(args.test)
    validation = validate(database, args.loso, args.placement, args.blend, leave_one_walk_out=args.lowo,
                          executor=_executor(args), test=test, plan=not args.no_plan,
                          fore_aft=args.fore_aft)
    if args.json:
        json.dump(_validation_report(validation, database, test, args), out, indent=1)
        out.write("\n")
        return 0
    _print_validation(validation, database, test, args, out)
    return 0


_AXES = ("x", "y", "z")


def _class_report(c: dict) -> dict:
    """A validation table's entry (over all walks or one stance class) as the JSON report has it."""
    return {"mean_cm": c["mean_cm"]["mean"], "sd_cm": c["sd_cm"]["mean"], "walks": c["walks"],
            "worst_cm": c["worst_cm"]["mean"], "worst_walk": c["worst_walk"],
            "per_axis_cm": {a: c["mean_cm"][a] for a in _AXES}, "sd_per_axis_cm": {a: c["sd_cm"][a] for a in _AXES},
            "angles_deg": c["angles_deg"], "angle_walks": c["angle_walks"]}


def _walk_report(w) -> dict:
    """One walk of a validation as the JSON report has it (angles in degrees, null where unknown)."""
    angles = None if w.angles_rms is None else {joint: None if not math.isfinite(v) else rad_to_deg(v)
                                                for joint, v in zip(("hip", "knee", "ankle"), w.angles_rms)}
    return {"walk": w.walk, "subject": w.subject, "stance_class": w.stance_class,
            "per_axis_cm": dict(zip(_AXES, m_to_cm(w.rms).tolist())), "mean_cm": m_to_cm(w.mean),
            "speed_generated_m_s": w.speed_generated, "speed_measured_m_s": w.speed_measured,
            "duration_ratio": w.duration_ratio, "angles_deg": angles, "refused": w.refused,
            "unplanned": w.unplanned, "pelvis_drop_cm": m_to_cm(w.drop)}


def _validation_report(validation, database, test, args: argparse.Namespace) -> dict:
    """``validate --json``: the figures over all walks, by stance class and per walk."""
    from ..method.choice import BANDWIDTHS

    table, example = validation.table(), validation.example()
    return {"mode": validation.mode, "database": database.id, "test": None if test is None else test.id,
            "reference_walks_left_out": validation.left_out, "walks": len(validation.walks),
            **{key: value for key, value in _class_report(table).items() if key not in ("walks", "worst_walk")},
            "example": {"walk": example.walk, "per_axis_cm": dict(zip(_AXES, m_to_cm(example.rms).tolist())),
                        "mean_cm": m_to_cm(example.mean)},
            "blend": args.blend, "placement": args.placement, "bandwidths_leg": BANDWIDTHS,
            "fore_aft": args.fore_aft,
            "worst_walk": table["worst_walk"], "refused": table["refused"], "unplanned": table["unplanned"],
            "largest_pelvis_drop_cm": table["largest_drop_cm"],
            "by_class": {name: _class_report(c) for name, c in table["by_class"].items()},
            "speed": validation.speeds(), "duration": validation.durations(),
            "per_walk": [_walk_report(w) for w in validation.walks]}


def _print_validation(validation, database, test, args: argparse.Namespace, out: TextIO) -> None:
    """``validate``'s text: the paper's table with ours beside it, per class, then per walk."""
    from ..studies.validate import PAPER

    table, example = validation.table(), validation.example()
    what = f"database {database.name}" if test is None else (
        f"database {test.name} from database {database.name} ({validation.left_out} of its walks, of subjects in "
        "both, left out)")
    print(f"{validation.mode} validation of {what} ({len(validation.walks)} walks; blend {args.blend}, placement "
          f"{args.placement}); RMS error (cm), paper eq. 2", file=out)
    print(f"{'':<36} {'x-axis':>7} {'y-axis':>7} {'z-axis':>7} {'mean':>7}", file=out)
    for label, values in _validation_rows(table, example, PAPER):
        print(f"{label:<36} " + " ".join(f"{v:7.2f}" for v in values), file=out)
    _print_validation_walks(validation, out)
    _print_validation_summary(validation, table, out)


def _validation_rows(table: dict, example, paper: dict) -> list[tuple[str, list[float]]]:
    keys = (*_AXES, "mean")
    rows = [
        (f"example walk {example.walk}", [*m_to_cm(example.rms), m_to_cm(example.mean)]),
        ("  paper's example", [paper["example_cm"][k] for k in keys]),
        ("mean over the database", [table["mean_cm"][k] for k in keys]),
        ("  paper", [paper["mean_cm"][k] for k in keys]),
        ("SD over the database", [table["sd_cm"][k] for k in keys]),
        ("  paper", [paper["sd_cm"][k] for k in keys]),
    ]
    for name, c in table["by_class"].items():
        rows += [(f"{name} ({c['walks']} walks): mean", [c["mean_cm"][k] for k in keys]),
                 ("  SD", [c["sd_cm"][k] for k in keys]),
                 (f"  worst {c['worst_walk'][:28]}", [c["worst_cm"][k] for k in keys])]
    return rows


def _print_validation_walks(validation, out: TextIO) -> None:
    """Per walk: the RMS per axis, the default speed generated against the measured one, the duration
    at the measured speed over the measured one, the angles' RMS, and whether the reach check refused it."""
    print(f"\n{'walk':<40} {'stance':<12} {'x':>6} {'y':>6} {'z':>6} {'mean':>6} {'speed generated':>15} "
          f"{'measured':>8} {'duration ratio':>14} {'hip':>5} {'knee':>5} {'ankle':>5}", file=out)
    print(f"{'':<40} {'':<12} {'cm':>6} {'cm':>6} {'cm':>6} {'cm':>6} {'m/s':>15} {'m/s':>8} {'':>14} "
          f"{'deg':>5} {'deg':>5} {'deg':>5}", file=out)
    for w in validation.walks:
        measured = "nominal" if w.speed_measured is None else f"{w.speed_measured:.2f}"
        ratio = "" if w.duration_ratio is None else f"{w.duration_ratio:.3f}"
        angles = ["" if w.angles_rms is None or not math.isfinite(v) else f"{rad_to_deg(v):.1f}"
                  for v in (w.angles_rms if w.angles_rms is not None else (math.nan,) * 3)]
        row = (f"{w.walk[:40]:<40} {w.stance_class:<12} " + " ".join(f"{v:6.2f}" for v in (*m_to_cm(w.rms), m_to_cm(w.mean)))
               + f" {w.speed_generated:15.2f} {measured:>8} {ratio:>14} " + " ".join(f"{a:>5}" for a in angles))
        print(row.rstrip() + ("  refused by the reach check" if w.refused else "")
              + ("  no double support: the main command refuses it" if w.unplanned else ""), file=out)


def _print_validation_summary(validation, table: dict, out: TextIO) -> None:
    """The speed, duration, angle and reach lines after the walks."""
    speeds, durations = validation.speeds(), validation.durations()
    if speeds["walks"]:
        print(f"speed over {speeds['walks']} walks with measured timing: generated - measured "
              f"{speeds['mean_error_m_s']:+.3f} m/s on average (mean absolute {speeds['mean_abs_error_m_s']:.3f}); "
              f"generated / measured {speeds['mean_ratio']:.3f}, SD {speeds['ratio_sd']:.3f}", file=out)
    if durations["walks"]:
        print(f"cycle duration at the measured speed over the measured one, over {durations['walks']} walks: "
              f"{durations['mean_ratio']:.3f}, SD {durations['ratio_sd']:.3f}", file=out)
    for name, c in [("all", table), *table["by_class"].items()]:
        if c["angle_walks"]:
            joints = ", ".join(f"{joint} {'-' if v is None else f'{v:.1f}'}" for joint, v in c["angles_deg"].items())
            print(f"angles' RMS against the walks' own (deg), {name} ({c['angle_walks']} walks): {joints}", file=out)
    print(f"reach check: {table['refused']} of {len(validation.walks)} walks refused at their own hypotheses; "
          f"the pelvis lowered by at most {table['largest_drop_cm']:.2f} cm about the double supports", file=out)
    if table["unplanned"]:
        print(f"contact plan: {table['unplanned']} walks without double support (a foot leaves before the other "
              "strikes), which the main command refuses", file=out)


def _target_of(inputs: list[Path], units: str, joints: Path | None = None):
    from ..targets import load_target
    from ..targets.bones import MESH_SUFFIXES
    from ..targets.target import TargetOptions

    if len(inputs) == 1:
        return load_target(inputs[0], TargetOptions(units=units, joints=joints))
    if not all(p.suffix.lower() in MESH_SUFFIXES for p in inputs):
        raise GaitExportError(", ".join(map(str, inputs)), "INPUT", "several inputs must all be bone mesh files",
                              "give one scene or descriptor, or .obj/.stl/.ply files named after their bones")
    return load_target(None, TargetOptions(meshes={p.stem: p for p in inputs}, units=units))


def _with_stance(target, text: str | None):
    """The target with the rest stance of a ``--stance HIP/KNEE`` option (degrees), if given: said so in its
    ``given`` fields, and no longer among its ``defaults`` (nor whatever its input gave)."""
    if text is None:
        return target
    hip, _, knee = text.partition("/")
    try:
        degrees = float(hip), float(knee)
        angles = deg_to_rad(degrees[0]), deg_to_rad(degrees[1])
        if not all(map(math.isfinite, angles)):
            raise ValueError
    except ValueError:
        raise GaitExportError("--stance", text, "is not HIP/KNEE in degrees", "write e.g. --stance 17.14/-31.62") from None
    defaults = [d for d in target.defaults if not d.startswith("rest_stance")]
    given = [*target.given, f"rest_stance = {degrees[0]:g} / {degrees[1]:g} deg (--stance)"]
    return dataclasses.replace(target, skeleton=target.skeleton.with_rest(*angles), defaults=defaults, given=given)


def _metres(centimetres: float | None) -> float | None:
    """An optional length option, cm -> m."""
    return None if centimetres is None else cm_to_m(centimetres)


def _report(walk, record: dict, outputs: list[Path], notes: list[str]) -> dict:
    chosen = {}
    for axis, c in record["chosen"].items():
        chosen[axis] = {k: v for k, v in c.items() if k != "blend"}
        if "blend" in c:  # the record keeps the blend too; the report says how many and the nearest's weight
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
        "hypotheses": {**record["hypotheses"], "speed_from": [d["walk"] for d in record["timing"]["speed_donors"]]},
        "timing": record["timing"],
        "notes": notes,
        **({"character": record["character"]} if "character" in record else {}),
    }


def _print_report(report: dict, out: TextIO) -> None:
    target, h = report["target"], report["hypotheses"]
    print(f"target   {target['name']} from {target['source']}: femur {target['femur_cm']['left']:.2f}/"
          f"{target['femur_cm']['right']:.2f} cm, tibia {target['tibia_cm']['left']:.2f}/{target['tibia_cm']['right']:.2f} cm, "
          f"hip spacing {target['hip_spacing_cm']:.2f} cm, rest stance {target['rest_stance_deg']['hip']:.2f} / "
          f"{target['rest_stance_deg']['knee']:.2f} deg", file=out)
    for default in target["defaults"]:
        print(f"         default: {default}", file=out)
    for given in target["given"]:
        print(f"         given:   {given}", file=out)
    if "character" in report:
        _print_character(report["character"], target["notes"], out)
    print(f"database {report['database']['name']} ({report['database']['walks']} walks), id {report['database']['id'][:16]}",
          file=out)
    print(f"walk     step {h['step_cm']:.1f} cm, spacing {h['spacing_cm']:.1f} cm, stance height "
          f"{h['stance_height_cm']:.1f} cm, speed {h['speed_m_s']:.2f} m/s, cycle {report['timing']['duration_s']:.3f} s "
          f"({report['timing']['how']})", file=out)
    for note in report["notes"]:
        print(f"         {note}", file=out)
    for axis, c in report["chosen"].items():
        blend = f"blend of {c['blended_walks']} walks ({c['effective_donors']:.1f} effective), nearest " \
            if "blended_walks" in c else ""
        weight = f", weight {c['weight']:.3f}" if "weight" in c else ""
        print(f"chosen   {axis}: {blend}{c['walk']} (subject {c['subject']}, {c['stance_class']} stance), "
              f"{m_to_cm(c['distance_m']):.2f} cm from the hypothesis{weight}", file=out)
        if "blended_walks" in c:
            classes = {}
            for donor in c["donors"]:
                classes[donor["stance_class"]] = classes.get(donor["stance_class"], 0.0) + donor["weight"]
            print("           weight by stance class: " + ", ".join(f"{name} {weight:.2f}" for name, weight in classes.items()),
                  file=out)
    k = report["corrections"]
    print(f"corrected step x{k['step_scale']:.4f}, spacing {m_to_cm(k['spacing_shift_m']):+.2f} cm, "
          f"stance {m_to_cm(k['stance_shift_m']):+.2f} cm", file=out)
    print(f"solved   IK max error {report['ik_max_error_mm']:.4f} mm, reach margin {report['reach_margin_cm']:.2f} cm",
          file=out)
    _print_outputs(report["outputs"], report.get("replaced", []), out)


def _existing_outputs(prefix: Path) -> set[Path]:
    """The files already there that a run of this prefix may replace: ``<prefix>*`` and its meshes in
    the OpenSim model's folder (``Geometry/<name>*``)."""
    folder = prefix.parent
    if not folder.is_dir():
        return set()
    return {*folder.glob(f"{prefix.name}*"), *(folder / "Geometry").glob(f"{prefix.name}*")}


def _print_outputs(outputs: list[str], replaced: list[str], out: TextIO) -> None:
    """A line per output, and one per folder of meshes (an OpenSim model's ``Geometry/``): how many, in
    which folder (``--json`` lists each)."""
    folders: dict[str, list[str]] = {}
    for path in outputs:
        if path.endswith(".vtp"):
            folders.setdefault(str(Path(path).parent), []).append(path)
            continue
        print(f"{'replaced' if path in replaced else 'wrote   '} {path}", file=out)
    for folder, meshes in folders.items():
        again = sum(path in replaced for path in meshes)
        print(f"{'replaced' if again == len(meshes) else 'wrote   '} {folder}{os.sep} ({len(meshes)} meshes of the "
              f"OpenSim model{f', {again} replaced' if 0 < again < len(meshes) else ''})", file=out)


def walk(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """The main job: measure or read the target, run the pipeline, write the assets, report."""
    from ..database.document import load_database
    from ..export import check_output, output_prefix
    from ..method.hypotheses import Hypotheses
    from ..method.plausibility import plausibility_warnings
    from ..method.retarget import default_step_spacing
    from ..pipeline import RunSettings, run

    clock = _Clock(err if args.verbose else None)
    formats = _formats(args.format)
    prefix = output_prefix(args.output, f"{args.inputs[0].stem}_walk", formats)
    check_output(prefix, formats)
    target = _target(args, err)
    clock.lap("target")
    database = load_database(args.db)
    clock.lap("database")
    notes = []
    step, spacing = default_step_spacing(database, target.skeleton)
    if args.step is None or args.spacing is None:
        notes.append(f"default {'step ' if args.step is None else ''}{'spacing ' if args.spacing is None else ''}"
                     "from the database's mean per leg length")
    hypotheses = Hypotheses(
        step=step if args.step is None else cm_to_m(args.step),
        spacing=spacing if args.spacing is None else cm_to_m(args.spacing),
        stance_height=_metres(args.stance_height),
        speed=args.speed,
    )
    existing = _existing_outputs(prefix)
    done = run(database, target, hypotheses, RunSettings(fps=args.fps, cycles=args.cycles, blend=args.blend,
                                                         loop=args.loop, arms=args.arms),
               prefix, formats)
    clock.lap("walk and assets")
    warnings = plausibility_warnings(done.walk, database) + _playback_warnings(args.fps, formats) + \
        _character_warnings(target, formats)
    if not args.json:
        for warning in warnings:
            print(f"gaitexport: warning: {warning}", file=err)
    report = _report(done.walk, done.record, done.outputs, notes)
    report["warnings"] = warnings
    report["replaced"] = [str(path) for path in done.outputs if path in existing]
    report["feet"] = done.feet
    if args.json:
        json.dump(report, out, indent=1)
        out.write("\n")
    elif not args.quiet:
        _print_report(report, out)
        _print_feet(done.feet, out, character=target.rig is not None)
    return 0


class _Clock:
    """Times the stages of a command for ``-v``: each lap printed on ``stream`` (None: silent)."""

    def __init__(self, stream: TextIO | None) -> None:
        import time

        self._now, self._stream = time.perf_counter, stream
        self._last = self._now()

    def lap(self, stage: str) -> None:
        now = self._now()
        if self._stream is not None:
            print(f"gaitexport: {stage}: {now - self._last:.3f} s", file=self._stream)
        self._last = now


BLENDER_FPS = 24.0
"""The frame rate Blender plays a USD stage at, whatever its timeCodesPerSecond says (Blender 5.0)."""


def _playback_warnings(fps: float, formats: list[str]) -> list[str]:
    """A note when a USD is written at a rate Blender will not play it at."""
    if fps == BLENDER_FPS or not any(name.startswith("usd") for name in formats):
        return []
    return [f"the USD is written at {fps:g} fps; Blender plays a USD at its scene's {BLENDER_FPS:g} fps whatever "
            f"the file says, so there the walk runs {BLENDER_FPS / fps:.2f} times its speed (use --fps 24 for Blender)"]


def _character_warnings(target, formats: list[str]) -> list[str]:
    """A note when a rigged character's walk is asked in an OpenSim model, which cannot hold the character."""
    models = [name for name in formats if name in ("osim", "mot")]
    if target.rig is None or not models:
        return []
    return [f"the .osim ({'/'.join(models)}) is OpenSim's Gait2392 scaled to the character's legs: OpenSim holds no "
            "skinned character (the character walks in the usda/usdc/usdz/glb/gltf/html)"]


def _print_character(character: dict, notes: str, out: TextIO) -> None:
    """What the walk found on a rigged character and did with it."""
    soles, feet = character["bind_sole_height_cm"], character["feet_cm"]
    print(f"character {notes}", file=out)
    print(f"         its soles stand {soles['left']:.2f} / {soles['right']:.2f} cm above the ground in its bind pose: "
          "the walk puts them on the ground", file=out)
    for side in ("left", "right"):
        f = feet[side]
        print(f"         {side} foot: the ankle {f['ankle_height']:.2f} cm above the sole, the heel {f['heel']:.2f} cm "
              f"behind it, the ball {f['ball']:.2f} cm ahead ({f['ball_height']:.2f} cm up), the toe tip "
              f"{f['toe_tip']:.2f} cm ahead", file=out)
    print(f"         arms: {character['arms']}", file=out)


def _print_feet(feet: dict, out: TextIO, character: bool = False) -> None:
    """The feet's figures of the animation written (:func:`gaitexport.pipeline.feet_of_animation`)."""
    for side in ("left", "right"):
        f = feet[side]
        clearance = "none" if f["toe_clearance_cm"] is None else f"{f['toe_clearance_cm']:.2f} cm"
        print(f"feet     {side}: on the ground the heel moves {f['heel_drift_mm']:.2f} mm, the ball "
              f"{f['ball_drift_mm']:.2f} mm, the toe {f['toe_drift_mm']:.2f} mm; toe clearance in swing {clearance}",
              file=out)
    lowest = "no mesh" if feet["lowest_vertex_mm"] is None else f"{round(feet['lowest_vertex_mm'], 2) + 0.0:.2f} mm"
    meshes = "the character's skinned meshes" if character else "the feet's meshes"
    print(f"feet     deepest below the ground {feet['max_penetration_mm']:.2f} mm, lowest vertex of {meshes} "
          f"{lowest} from the ground", file=out)


def _formats(text: str) -> list[str]:
    """The formats of a ``--format`` option, lower case, each once."""
    return list(dict.fromkeys(f.strip().lower() for f in text.split(",") if f.strip()))


def _target(args: argparse.Namespace, err: TextIO):
    """The target of the inputs with the ``--stance`` option applied; its warnings printed."""
    target, warnings = _target_of(args.inputs, args.units, args.joints)
    for warning in warnings:
        print(f"gaitexport: warning: {warning}", file=err)
    return _with_stance(target, args.stance)


def sweep(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..database.document import load_database
    from ..export import DEFAULT_FORMATS, check_output, output_prefix
    from ..pipeline import RunSettings, run
    from ..studies.sweep import ENVELOPE_OF, RANK, SweepGrid, best_envelopes, parse_range, run_sweep, write_parquet
    from ..studies.sweep_figure import preload, write_sweep_png

    grid = SweepGrid(tuple(cm_to_m(v) for v in parse_range(args.step, "step")),
                     tuple(cm_to_m(v) for v in parse_range(args.spacing, "spacing")), _stances(args))
    prefix = output_prefix(args.output, f"{args.inputs[0].stem}_sweep", ["csv", "png", "parquet"])
    check_output(prefix, [])
    _check_jobs(args)
    if not 0 <= args.top <= MAX_TOP:
        raise GaitExportError("-", "top", f"{args.top} is outside 0-{MAX_TOP}", f"give at most {MAX_TOP} assets")
    target, warnings = _target_of(args.inputs, args.units, args.joints)
    for warning in warnings:
        print(f"gaitexport: warning: {warning}", file=err)
    for stance in grid.stances:  # a stance outside the skeleton's limits is the user's error here, not a row's
        stance.target(target)
    database = load_database(args.db, compact=True)  # a bad database is the user's error here, not the workers'
    settings = RunSettings(fps=args.fps)
    settings.check()
    prefix.parent.mkdir(parents=True, exist_ok=True)
    table = prefix.parent / f"{prefix.name}.csv"
    bar = _progress_bar(err, args.quiet)
    executor = _executor(args)
    preloaded: list = []

    def progress(rows: int) -> None:
        bar.update(rows)
        if not preloaded:  # after the first chunk: the workers are forked, never during an import
            preloaded.append(preload(grid))

    try:
        summary = run_sweep(target, grid, table, database, settings, executor, args.resume,
                            max(args.top, ENVELOPE_OF), progress=progress,
                            started=lambda kept, todo: bar.reset(total=todo))
    except KeyboardInterrupt:
        bar.close()
        error_line(f"interrupted; {table} holds the hypotheses that finished, in grid order "
                   "(--resume continues)", err)
        return 130
    bar.close()
    envelopes = best_envelopes(summary, database, target, grid, settings)
    written = [table, write_sweep_png(summary, grid, envelopes, target.skeleton.name, prefix.parent / f"{prefix.name}.png",
                                      f"{database.name} ({len(database.walks)} walks, {database.id[:12]})",
                                      preloaded[0].blank() if preloaded else None)]
    written += [p for p in [write_parquet(table, prefix.parent / f"{prefix.name}.parquet")] if p]
    for rank, index in enumerate(summary.best[:args.top], start=1):
        written += run(database, grid.stance_of(index).target(target), grid.hypotheses(index), settings,
                       prefix.parent / f"{prefix.name}_top{rank}", list(DEFAULT_FORMATS)).outputs
    if not args.quiet:
        print(f"{summary.total} hypotheses for {target.skeleton.name}: {summary.feasible} feasible "
              f"({summary.made} made in this run)", file=out)
        for rank, index in enumerate(summary.best[:5], start=1):
            h = grid.hypotheses(index)
            stance = f", {grid.stance_of(index).label()}" if len(grid.stances) > 1 else ""
            print(f"  best {rank}: step {m_to_cm(h.step):5.1f} cm, spacing {m_to_cm(h.spacing):4.1f} cm{stance} "
                  f"(least {RANK})", file=out)
        print("\n".join(f"wrote    {path}" for path in written), file=out)
    return 0


MAX_TOP = 1000
"""The most assets ``sweep --top`` writes."""


def _stances(args: argparse.Namespace) -> tuple:
    """The sweep's stances: of ``--stance-height`` (cm, a range or a list), of ``--stance`` (HIP/KNEE pairs,
    degrees: one, a list, or ranges of as many values), else the target's own."""
    from ..studies.sweep import Stance, parse_range

    if args.stance_height is not None:
        return tuple(Stance(height=cm_to_m(v)) for v in parse_range(args.stance_height, "stance_height"))
    if args.stance is None:
        return (Stance(),)
    text = args.stance
    if ":" in text:
        hips, _, knees = text.partition("/")
        hips, knees = _signed_range(hips), _signed_range(knees)
        if len(hips) != len(knees):
            raise GaitExportError("--stance", text, f"pairs {len(hips)} hip angles with {len(knees)} knee angles",
                                  "give two ranges of as many values, e.g. --stance 10:30:10/-20:-60:-20")
        pairs = list(zip(hips, knees))
    else:
        pairs = [_stance_pair(part, text) for part in text.split(",")]
    return tuple(Stance(rest=(deg_to_rad(hip), deg_to_rad(knee))) for hip, knee in pairs)


def _signed_range(part: str) -> list[float]:
    """One side of a ``--stance`` range, START:STOP:INCREMENT in degrees, the increment of either sign
    (knee angles fall as hip angles rise): a falling range is the rising one of its negated values."""
    from ..studies.sweep import parse_range

    try:
        fields = [float(f) for f in part.split(":")]
    except ValueError:
        fields = []  # not numbers: parse_range names the range
    if len(fields) != 3 or not fields[2] < 0:
        return parse_range(part, "rest_stance")
    return [-value for value in parse_range(":".join(str(-f) for f in fields), "rest_stance")]


def _stance_pair(part: str, text: str) -> tuple[float, float]:
    """One HIP/KNEE pair of a ``--stance`` list, degrees."""
    hip, _, knee = part.partition("/")
    try:
        pair = float(hip), float(knee)
        if not all(map(math.isfinite, pair)):
            raise ValueError
    except ValueError:
        raise GaitExportError("--stance", text, "is not HIP/KNEE in degrees, or a list of them",
                              "write e.g. --stance 17.14/-31.62 or 10/-20,20/-40") from None
    return pair


def _progress_bar(err: TextIO, quiet: bool):
    """A tqdm bar on ``err`` for ``sweep`` (hypotheses done, their rate, the time left); silent when
    quiet or not a terminal."""
    from tqdm import tqdm

    return tqdm(total=0, unit="hypotheses", file=err, disable=quiet or not err.isatty(), smoothing=0.05,
                dynamic_ncols=True)


def inspect(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..export import read_record

    record, _ = read_record(args.asset)
    json.dump(record, out, indent=1, sort_keys=True)
    out.write("\n")
    return 0


def reproduce(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..database.document import load_database
    from ..export import output_prefix, read_record, write_assets
    from ..pipeline import REPRODUCE_TOLERANCE, record_of, rerun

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
    from ..targets import load_target
    from ..targets.descriptor import write_descriptor
    from ..targets.target import TargetOptions

    options = TargetOptions(_mesh_roles(args.mesh), args.units, args.up, args.forward, args.name, args.joints)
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


