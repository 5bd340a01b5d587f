"""C3D events whose side is only in their label (``LHS``, ``RTO``, ``Left Foot Strike``...), with no
EVENT:CONTEXTS parameter: read and used, on the synthetic walker (known answers)."""

from __future__ import annotations

import pytest

from gaitexport.capture.c3d import _side_and_kind, read_c3d
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps

import walker

STYLES = {
    "letters": {("Left", "Foot Strike"): "LHS", ("Left", "Foot Off"): "LTO",
                ("Right", "Foot Strike"): "RHS", ("Right", "Foot Off"): "RTO"},
    "words": {("Left", "Foot Strike"): "Left Foot Strike", ("Left", "Foot Off"): "Left Foot Off",
              ("Right", "Foot Strike"): "Right Foot Strike", ("Right", "Foot Off"): "Right Foot Off"},
    "underscored": {("Left", "Foot Strike"): "L_FS", ("Left", "Foot Off"): "L_FO",
                    ("Right", "Foot Strike"): "R_IC", ("Right", "Foot Off"): "R_TO"},
}


@pytest.mark.parametrize(("label", "context", "expected"), [
    ("LHS", "", ("left", "foot_strike")), ("RTO", "", ("right", "foot_off")),
    ("Left Foot Strike", "", ("left", "foot_strike")), ("Right Foot Off", "General", ("right", "foot_off")),
    ("R_IC", "", ("right", "foot_strike")), ("Foot Strike", "Left", ("left", "foot_strike")),
    ("FO", "Right", ("right", "foot_off")), ("Foot Strike", "", (None, "foot_strike")),
    ("Event", "Left", ("left", None)), ("LXX", "", (None, None)),
])
def test_side_and_kind_from_label_or_context(label, context, expected):
    assert _side_and_kind(label, context) == expected


@pytest.mark.parametrize("style", sorted(STYLES))
def test_events_without_contexts_are_used(tmp_path, style):
    w = walker.walk()
    events = [(side, STYLES[style][(side, label)], time)
              for side, label, time in walker.truth_events(w, "left") + walker.truth_events(w, "right")]
    path = walker.write_c3d(tmp_path / "events.c3d", walker.markers(w, "model"), first_frame=351, events=events,
                            event_contexts=False)
    trial = read_c3d(path)
    assert len(trial.events) == len(events)
    cycles, _ = extract_cycles(joint_centres(trial, builtin_maps()))
    assert cycles
    one_frame = 1.01 / (walker.CYCLE_S * walker.RATE)
    for cycle in cycles:
        assert cycle.events_from_file
        phase = cycle.time / cycle.duration
        assert cycle.foot_strike == pytest.approx(phase[cycle.points[1]], abs=one_frame)
        assert cycle.foot_off == pytest.approx(phase[cycle.points[3]], abs=one_frame)
