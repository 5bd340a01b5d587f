"""Figures: PNG at 300 dpi, SVG and PDF, byte-identical when written twice, the SVG's text; the cycle
sampled from the continuous solution from the right foot's strike."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from gaitexport.database.document import load_database
from gaitexport.export import FORMATS, write_assets
from gaitexport.export.events import gait_events
from gaitexport.export.plots import CYCLE_SAMPLES, sample_cycle
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.model.chain import DOF_NAMES
from gaitexport.pipeline import RunSettings, generate, record_of
from gaitexport.targets.bones import measure_files

from paths import FIXTURES

DATABASE = load_database()
FIGURES = ("png", "svg", "pdf")


@pytest.fixture(scope="module")
def lucy():
    target, _ = measure_files(FIXTURES / "lucy.glb")
    walk = generate(DATABASE, target, Hypotheses(step=0.35, spacing=0.04), RunSettings())
    return walk, record_of(walk, DATABASE)


@pytest.fixture(scope="module")
def figures(lucy, tmp_path_factory):
    walk, record = lucy
    written = {}
    for run in ("a", "b"):
        folder = tmp_path_factory.mktemp(run)
        written[run] = {p.name: p for p in write_assets(walk, record, folder / "lucy", list(FIGURES))}
    return written


def _png_dpi(data: bytes) -> tuple[float, float]:
    """The pixels per inch of a PNG's pHYs chunk (x, y)."""
    offset = 8
    while offset < len(data):
        length, kind = struct.unpack(">I4s", data[offset:offset + 8])
        if kind == b"pHYs":
            x, y, unit = struct.unpack(">IIB", data[offset + 8:offset + 17])
            assert unit == 1  # metres
            return x * 0.0254, y * 0.0254
        offset += 12 + length
    raise AssertionError("no pHYs chunk")


def test_every_figure_format_is_a_row_and_writes_both_figures(figures):
    assert set(FIGURES) <= set(FORMATS)
    assert set(figures["a"]) == {f"lucy_{figure}.{kind}" for figure in ("angles", "poulaines") for kind in FIGURES}


def test_figures_are_byte_identical_when_written_twice(figures):
    for name, path in figures["a"].items():
        assert path.read_bytes() == figures["b"][name].read_bytes(), name


def test_png_is_300_dpi_at_a_journal_width(figures):
    from PIL import Image

    for name in ("lucy_angles.png", "lucy_poulaines.png"):
        data = figures["a"][name].read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert _png_dpi(data) == pytest.approx((300.0, 300.0), abs=0.1)
        width, _ = Image.open(figures["a"][name]).size
        assert width == 7.2 * 300  # 7.2 in, a two-column figure


def test_svg_parses_and_carries_the_panel_labels_as_text(figures):
    for name, labels in (("lucy_angles.svg", ["knee flexion (+)", "ankle dorsiflexion (+)", "gait cycle (%)",
                                              "angle (deg)", "right stance", "left toe off", "database default"]),
                         ("lucy_poulaines.svg", ["frontal (y, z)", "forward x (cm)", "vertical z (cm)",
                                                 "lateral y (cm, left +)", "right stance", "step 35 cm"])):
        root = ElementTree.parse(figures["a"][name]).getroot()
        text = " ".join("".join(element.itertext()) for element in root.iter("{http://www.w3.org/2000/svg}text"))
        for label in labels:
            assert label in text, (name, label)
        assert "<dc:date>" not in figures["a"][name].read_text()


def test_pdf_has_no_date(figures):
    data = figures["a"]["lucy_angles.pdf"].read_bytes()
    assert data[:5] == b"%PDF-" and b"/CreationDate" not in data and b"/Producer" not in data


def test_cycle_is_sampled_finely_from_the_right_foot_strike(lucy):
    walk, _ = lucy
    curves = sample_cycle(walk)
    duration = walk.retargeted.duration
    assert CYCLE_SAMPLES >= 101 and len(curves.percent) == len(curves.time) == len(curves.angles) == CYCLE_SAMPLES
    assert curves.time[-1] - curves.time[0] == pytest.approx(duration, abs=1e-9)
    strikes = [e.time % duration for e in gait_events(walk) if e.side == "right" and e.kind == "foot_strike"]
    assert curves.time[0] % duration == pytest.approx(strikes[0], abs=1.0 / walk.fps)  # read at the frames
    assert curves.events[("right", "foot_strike")] == 0.0
    assert 50.0 < curves.events[("right", "foot_off")] < 75.0  # stance: about 60 % of the cycle
    assert 0.0 < curves.events[("left", "foot_off")] < 25.0


def test_sampled_cycle_is_the_walk_and_smooth(lucy):
    walk, _ = lucy
    curves = sample_cycle(walk)
    duration = walk.retargeted.duration
    at_frames = 100.0 * ((walk.time - curves.time[0]) % duration) / duration
    for column in range(len(DOF_NAMES)):  # the animation's frames, within the solver's path dependence
        resampled = np.interp(at_frames, curves.percent, curves.angles[:, column])
        assert np.abs(np.degrees(resampled - walk.angles[:, column])).max() < 2.0, DOF_NAMES[column]
    for column in range(2):
        resampled = np.interp(at_frames, curves.percent, curves.ankle_angles[:, column])
        assert np.abs(np.degrees(resampled - walk.ankle_angles[:, column])).max() < 1.0
    knee = curves.column("knee_flexion_r")
    assert knee.max() - knee.min() > 25.0
    assert np.abs(np.diff(knee, 2)).max() < 3.0  # degrees per (0.5 % of the cycle)^2: no kinked peak
    assert np.abs(knee[-1] - knee[0]) < 1.0  # the cycle closes


def test_right_stance_of_the_figure_is_the_walk_s(lucy):
    walk, _ = lucy
    curves = sample_cycle(walk)
    right = walk.plan.at(curves.time).stance[:, 1]  # where the plan has the right foot on the ground
    in_figure = curves.percent <= curves.events[("right", "foot_off")]
    assert np.mean(right == in_figure) > 0.85  # the gait events vs the poulaine's points 2 and 4
