"""The figures of docs/validation.md's "Where the angles' error comes from", measured on the shipped code.

    python docs/angles_study.py          # about 1 s

Each walk of the default database is rebuilt from the other subjects (leave-one-subject-out, as
``gaitexport validate --loso``), its events settled and its contacts planned as the main command plans a
walk; then, over the normal walks, prints the mean knee flexion (degrees) from each side's foot strike:
the plan's (what ``validate`` compares), the retargeted loop's alone (the poulaine without the plan's
corrections) and the walks' own; the knee each walk's own fitted loop gives at its own strike; how far
settling moved the strikes and the foot offs (fractions of the loop's phase); point 2's phase before the
strike; and the hip-ankle distance over the leg about the strike. A study, not a test: it prints figures.
"""

from __future__ import annotations

import numpy as np

from gaitexport.database.document import load_database
from gaitexport.method.contacts import plan_many, planned_leg_angles_many
from gaitexport.method.feet import feet_of, settled_with_pitches
from gaitexport.method.stance import events_of
from gaitexport.model.poulaine import HermiteLoop
from gaitexport.studies.validate import rebuilt_walks
from gaitexport.targets.target import Target

SAMPLES = 101
"""Points of a cycle from a side's foot strike, as the walks' angles."""
AROUND = np.linspace(-0.12, 0.12, 13)
"""Loop phases about the strike at which the hip-ankle distance is read."""


def knee(femur: float, tibia: float, distance: np.ndarray) -> np.ndarray:
    """(n,) knee flexion, degrees, of a two-link leg whose hip-ankle distances are (n,) metres."""
    reach = np.minimum(distance, femur + tibia)
    return np.degrees(np.pi - np.arccos(np.clip((femur**2 + tibia**2 - reach**2) / (2 * femur * tibia), -1, 1)))


def signed(phase: float) -> float:
    """A difference of loop phases in [-0.5, 0.5)."""
    return (phase + 0.5) % 1.0 - 0.5


def rebuilt(database):
    """(database walk, retargeted walk, settled walk, plan) of every walk, rebuilt from the other subjects."""
    made = rebuilt_walks(database, "leave-one-subject-out")
    feet = [feet_of(Target(result.skeleton, walk.id)) for walk, result in made]
    settled, pitches = settled_with_pitches(database, [result for _, result in made], feet)
    plans = plan_many(settled, feet, pitches)
    return [(walk, result, again, plan) for (walk, result), again, plan in zip(made, settled, plans)]


def main() -> None:
    database = load_database()
    walks = rebuilt(database)
    normal = [entry for entry in walks if entry[0].record["stance_class"] == "normal"]
    planned = planned_leg_angles_many([plan for *_, plan in normal], [walk.side for walk, *_ in normal], SAMPLES)
    times = [events_of(plan.walk).times(walk.side)[0] + np.linspace(0, 1, SAMPLES) * plan.walk.duration
             for walk, *_, plan in normal]
    loop_knee, own_knee, near, own_near = [], [], [], []
    for (walk, _, settled, plan), time in zip(normal, times):
        skeleton = plan.walk.skeleton
        femur, tibia, hip = skeleton.femur_left, skeleton.tibia_left, np.array([0, 0.5 * skeleton.hip_spacing, 0])
        ankles = plan.walk.ankles_at(time)[0 if walk.side == "left" else 1]
        loop_knee.append(knee(femur, tibia, np.linalg.norm(ankles - hip * (1 if walk.side == "left" else -1), axis=1)))
        leg = femur + tibia
        near.append(np.linalg.norm(settled.loop_left.evaluate(np.mod(settled.strike_phase + AROUND, 1)) - hip, axis=1) / leg)
        model, length = walk.record["model"], walk.record["parameters"]["leg_length_m"]
        own = HermiteLoop(np.asarray(model["points"]) * length, np.asarray(model["tangents"]) * length, np.asarray(model["phases"]))
        strike = walk.record["parameters"]["foot_strike_phase"]
        distance = np.linalg.norm(own.evaluate(np.mod(strike + AROUND, 1)) - hip, axis=1) / leg
        own_near.append(distance)
        own_knee.append(knee(femur, tibia, np.array([distance[len(AROUND) // 2] * leg]))[0])
    measured = np.degrees([np.asarray(walk.record["angles"]["knee_rad"]) for walk, *_ in normal])
    curves = {"plan": np.degrees([angles[1] for angles in planned]), "loop alone": np.array(loop_knee), "measured": measured}
    print(f"knee flexion (deg), mean of the {len(normal)} normal walks, at fractions of the cycle from the strike:")
    print("  " + " ".join(f"{p:5.2f}" for p in np.linspace(0, 1, 26)))
    for name, curve in curves.items():
        print(f"  {' '.join(f'{x:5.0f}' for x in curve.mean(axis=0)[::4])}   {name}")
    print(f"knee from each walk's own fitted loop at its own strike: {np.mean(own_knee):.1f} deg")
    strikes = np.array([(settled.strike_phase - result.strike_phase) % 1.0 for _, result, settled, _ in walks])
    offs = np.array([(result.off_phase - settled.off_phase) % 1.0 for _, result, settled, _ in walks])
    print(f"settled strike after the donors' (loop phase): mean {strikes.mean():.3f}, {strikes.min():.3f} to "
          f"{strikes.max():.3f}, {np.sum(strikes >= 0.059)} of {len(walks)} at the search's end")
    print(f"settled foot off before the donors': mean {offs.mean():.3f}, {offs.min():.3f} to {offs.max():.3f}")
    print("point 2 before the strike (loop phase, normal walks): donors' {:.3f}, settled {:.3f}, a walk's own {:.3f}".format(
        np.mean([signed(result.strike_phase - result.loop_left.phases[1]) for _, result, _, _ in normal]),
        np.mean([signed(settled.strike_phase - settled.loop_left.phases[1]) for _, _, settled, _ in normal]),
        np.mean([signed(walk.record["parameters"]["foot_strike_phase"] - walk.record["model"]["phases"][1])
                 for walk, *_ in normal])))
    print("hip-ankle distance over the leg at loop phases about the strike (normal walks):")
    print("  " + " ".join(f"{p:+.2f}" for p in AROUND))
    print("  " + " ".join(f"{x:.3f}" for x in np.mean(near, axis=0)) + "   generated, from its settled strike")
    print("  " + " ".join(f"{x:.3f}" for x in np.mean(own_near, axis=0)) + "   each walk's own loop, from its strike")


if __name__ == "__main__":
    main()
