"""The shared parsing of an OpenSim model's joints: frames, functions and their errors, in the caller's class."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.errors import CaptureError, SkeletonError
from gaitexport.io.osim import MAX_OSIM_VALUE, read_osim_joints, spatial_transform

KNEE = """<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="leg"><JointSet><objects>
<CustomJoint name="knee_r"><socket_parent_frame>femur_offset</socket_parent_frame>
<socket_child_frame>tibia_offset</socket_child_frame>
<frames><PhysicalOffsetFrame name="femur_offset"><socket_parent>/bodyset/femur_r</socket_parent>
<translation>0.1 -0.4 0.05</translation><orientation>0 0 {turn}</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="tibia_offset"><socket_parent>/bodyset/tibia_r</socket_parent>
<translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame></frames>
<SpatialTransform>
<TransformAxis name="rotation1"><coordinates>knee_angle_r</coordinates><axis>0 0 1</axis>
<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
<TransformAxis name="translation1"><coordinates>knee_angle_r</coordinates><axis>{axis}</axis>
<{function} name="function">{body}</{function}></TransformAxis>
</SpatialTransform></CustomJoint></objects></JointSet></Model></OpenSimDocument>
"""
SPLINE = "<x>-1 -0.5 0.5 1</x><y>0 0.01 0.03 0.02</y>"
"""Knots on either side of 0 (as Gait2392's knee translations): linear and cubic differ there."""


def _model(tmp_path, turn="0", axis="2 0 0", function="SimmSpline", body=SPLINE):
    path = tmp_path / "leg.osim"
    path.write_text(KNEE.format(turn=turn, axis=axis, function=function, body=body), encoding="utf-8")
    return path


def test_frames_are_read_as_written(tmp_path):
    joints = read_osim_joints(_model(tmp_path, turn="0.5"), SkeletonError)
    knee = joints.joints["knee_r"]
    assert (joints.name, knee.kind, knee.parent, knee.child) == ("leg", "CustomJoint", "femur_r", "tibia_r")
    np.testing.assert_allclose(knee.parent_offset[:3, 3], [0.1, -0.4, 0.05], atol=1e-15)
    np.testing.assert_allclose(knee.parent_offset[:2, :2], [[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]],
                               atol=1e-15)
    np.testing.assert_array_equal(knee.child_offset, np.eye(4))


def test_splines_cubic_or_linear_and_unit_axes(tmp_path):
    """At 0, between the knots -0.5 and 0.5: linear interpolation gives 0.02; the cubic spline through the four
    knots another value; the translation is along the axis made unit (2 0 0 -> x)."""
    knee = read_osim_joints(_model(tmp_path), CaptureError).joints["knee_r"].element
    linear = spatial_transform("leg.osim", knee, {}, CaptureError, linear_splines=True)
    cubic = spatial_transform("leg.osim", knee, {}, CaptureError)
    np.testing.assert_allclose(linear[:3, 3], [0.02, 0.0, 0.0], atol=1e-15)
    assert abs(cubic[0, 3] - 0.02) > 1e-4 and cubic[1:3, 3].tolist() == [0.0, 0.0]
    turned = spatial_transform("leg.osim", knee, {"knee_angle_r": 0.3}, CaptureError)
    np.testing.assert_allclose(turned[:2, :2], [[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]], atol=1e-15)


def test_multiplier_scales_its_function(tmp_path):
    body = "<scale>2</scale><function><Constant><value>0.05</value></Constant></function>"
    knee = read_osim_joints(_model(tmp_path, function="MultiplierFunction", body=body), SkeletonError).joints["knee_r"]
    assert spatial_transform("leg.osim", knee.element, {}, SkeletonError)[0, 3] == pytest.approx(0.1, abs=1e-15)


NESTED = "<function><MultiplierFunction>" * 9 + "<function><Constant/></function>" + "</MultiplierFunction></function>" * 9


@pytest.mark.parametrize("error", [CaptureError, SkeletonError])
@pytest.mark.parametrize("change, field, problem", [
    ({"turn": "abc"}, "knee_r/femur_offset/orientation", "'0 0 abc' is not a list of numbers"),
    ({"turn": "1 2"}, "knee_r/femur_offset/orientation", "holds 4 numbers, not 3"),
    ({"turn": "inf"}, "knee_r/femur_offset/orientation", f"holds a value that is not finite or beyond {MAX_OSIM_VALUE:g}"),
    ({"turn": "2e3"}, "knee_r/femur_offset/orientation", f"holds a value that is not finite or beyond {MAX_OSIM_VALUE:g}"),
    ({"body": "<y>0 1</y>"}, "knee_r/TransformAxis[translation1]/SimmSpline/x", "missing"),
    ({"body": "<x>0 0</x><y>0 1</y>"}, "knee_r/TransformAxis[translation1]/SimmSpline",
     "2 increasing knots x expected"),
    ({"axis": "0 0 0"}, "knee_r/TransformAxis[translation1]/axis", "a translation axis of zero length"),
    ({"function": "Constant", "body": "<value>1 2</value>"}, "knee_r/TransformAxis[translation1]/Constant/value",
     "holds 2 numbers, not 1"),
    ({"function": "Polynomial", "body": ""}, "knee_r/TransformAxis[translation1]/Polynomial",
     "is a function type gaitexport does not evaluate"),
    ({"function": "MultiplierFunction", "body": NESTED}, "knee_r/TransformAxis[translation1]" +
     "/MultiplierFunction" * 9, "more than 8 nested"),
])
def test_errors_name_the_element_in_the_callers_class(tmp_path, error, change, field, problem):
    path = _model(tmp_path, **change)
    with pytest.raises(error) as raised:
        spatial_transform(str(path), read_osim_joints(path, error).joints["knee_r"].element, {}, error)
    assert raised.value.field == field and problem in raised.value.problem
    assert "\n" not in raised.value.one_line() and str(path) in raised.value.one_line()


@pytest.mark.parametrize("text", ["<Model/>", '<!DOCTYPE m [<!ENTITY a "b">]><OpenSimDocument/>'])
def test_not_a_model_or_a_declaration_is_refused(tmp_path, text):
    path = tmp_path / "x.osim"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(CaptureError) as raised:
        read_osim_joints(path, CaptureError)
    assert raised.value.source == str(path)
