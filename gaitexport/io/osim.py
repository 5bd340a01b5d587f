"""The joints of an OpenSim model (.osim, 4.x format), parsed once for every reader of a model.

A model is ``OpenSimDocument/Model``; its joints are ``JointSet/objects/*``. Each joint names
its parent and child frames (``socket_parent_frame``, ``socket_child_frame``): a
``PhysicalOffsetFrame`` of the joint, a ``translation`` (metres) and an ``orientation``
(body-fixed X-Y-Z Euler angles, radians: OpenSim's convention) in the body its
``socket_parent`` names, or else that body itself. A ``CustomJoint``'s ``SpatialTransform``
holds up to three rotation and three translation ``TransformAxis``: a function of one coordinate
along or about an ``axis``, applied in their order, each rotation about its axis in the frame the
previous one left.

The model is untrusted: it is read without a document type declaration (:func:`read_xml`),
bounded in size, and every number read is finite and within :data:`MAX_OSIM_VALUE`. Errors are
raised as the caller's own class (a capture's :class:`~gaitexport.errors.CaptureError`, a
target's :class:`~gaitexport.errors.SkeletonError`), their field naming the joint and element.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.rotations import body_xyz_rotation, rotation_about
from .files import read_xml
from .numbers import parse_numbers

__all__ = ["OsimJoint", "OsimJointSet", "read_osim_joints", "spatial_transform", "transform",
           "vector", "MAX_OSIM_BYTES", "MAX_OSIM_VALUE"]

MAX_OSIM_BYTES = 64 * 1024 * 1024
"""Largest .osim file read, bytes (Rajagopal 2016, full body with muscles: 0.9 MB)."""
MAX_OSIM_VALUE = 1e3
"""Largest absolute value read from a model's joints (metres, radians or unitless axis components)."""
_MAX_NESTING = 8
"""Deepest nesting of functions (a ``MultiplierFunction`` around a spline is 2)."""
_REMEDY = "fix the model"
_ROTATIONS = ("rotation1", "rotation2", "rotation3")
_TRANSLATIONS = ("translation1", "translation2", "translation3")
_SPLINES = ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction", "GCVSpline")
_FUNCTIONS = ("MultiplierFunction", "Constant", "LinearFunction", *_SPLINES)


@dataclass
class OsimJoint:
    """One joint of a model, as written (not posed).

    Attributes
    ----------
    name, kind : str
        The joint's name and element tag (``CustomJoint``, ``PinJoint``...).
    parent, child : str
        The bodies its parent and child frames are fixed in.
    parent_offset, child_offset : (4, 4) float arrays
        Those frames in their bodies (homogeneous transforms, metres).
    element : Element
        The joint's XML element (its coordinates and spatial transform).
    """

    name: str
    kind: str
    parent: str
    child: str
    parent_offset: np.ndarray
    child_offset: np.ndarray
    element: ElementTree.Element


@dataclass
class OsimJointSet:
    """A model's joints by name, and the ``Model`` element they are in (its bodies, its meshes)."""

    name: str
    source: str
    joints: dict[str, OsimJoint]
    model: ElementTree.Element


def transform(rotation_matrix: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform of a (3, 3) rotation and a (3,) translation (metres)."""
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation_matrix, translation
    return matrix


def _element_numbers(source: str, element: ElementTree.Element, tag: str, default: str | None, where: str,
             error: type[InputError], count: int | None = None) -> np.ndarray:
    """The floats of ``element``'s child ``tag`` (``default`` when absent; an error when None), each finite
    and within :data:`MAX_OSIM_VALUE`; ``count`` of them when given."""
    text = element.findtext(tag)
    if text is None:
        if default is None:
            raise error(source, f"{where}/{tag}", "missing", "give a complete OpenSim model")
        text = default
    return parse_numbers(text, source, f"{where}/{tag}", error, _REMEDY, limit=MAX_OSIM_VALUE, count=count)


def vector(source: str, element: ElementTree.Element, tag: str, where: str, error: type[InputError],
           default: str = "0 0 0") -> np.ndarray:
    """(3,) floats of ``element``'s child ``tag`` (``default`` when absent), finite and bounded."""
    return _element_numbers(source, element, tag, default, where, error, count=3)


def _body_of(path_text: str) -> str:
    return path_text.strip().rstrip("/").split("/")[-1]


def _frame(source: str, joint: ElementTree.Element, socket: str, error: type[InputError]) -> tuple[str, np.ndarray]:
    """(body name, (4, 4) offset of the frame in the body, metres) a joint's socket names."""
    frame_name = _body_of(joint.findtext(socket, default=""))
    for frame in joint.iter("PhysicalOffsetFrame"):
        if frame.get("name") == frame_name:
            where = f"{joint.get('name')}/{frame_name}"
            turn = body_xyz_rotation(vector(source, frame, "orientation", where, error))
            return _body_of(frame.findtext("socket_parent", "")), transform(turn, vector(source, frame, "translation",
                                                                                        where, error))
    return frame_name, np.eye(4)


def read_osim_joints(path: str | Path, error: type[InputError]) -> OsimJointSet:
    """The joints of an OpenSim model, their frames read (the model is not posed).

    Parameters
    ----------
    path : str or Path
    error : InputError subclass
        The class the caller raises for a bad model.

    Raises
    ------
    error
        Not a regular UTF-8 XML file of at most :data:`MAX_OSIM_BYTES`, a document type
        declaration, no ``OpenSimDocument/Model``, or a frame's values missing, not numbers, not
        finite or not bounded (the joint and element are named).
    """
    path = Path(path)
    root = read_xml(path, "an OpenSim model (.osim)", error, MAX_OSIM_BYTES)
    model = root.find("Model")
    if root.tag != "OpenSimDocument" or model is None:
        raise error(path, "-", "not an OpenSim model (no OpenSimDocument/Model)", "give an OpenSim 4 model (.osim)")
    source, joints = str(path), {}
    for element in model.iterfind("JointSet/objects/*"):
        parent, parent_offset = _frame(source, element, "socket_parent_frame", error)
        child, child_offset = _frame(source, element, "socket_child_frame", error)
        name = element.get("name", element.tag)
        joints[name] = OsimJoint(name, element.tag, parent, child, parent_offset, child_offset, element)
    return OsimJointSet(model.get("name", path.stem), source, joints, model)


def _spline_value(source: str, function: ElementTree.Element, x: float, where: str, error: type[InputError],
                  linear: bool) -> float:
    """A spline of one coordinate at ``x``: cubic through 4 knots or more unless ``linear`` (or piecewise linear)."""
    knots = _element_numbers(source, function, "x", None, where, error)
    values = _element_numbers(source, function, "y", None, where, error)
    if len(knots) < 2 or len(knots) != len(values) or np.any(np.diff(knots) <= 0):
        raise error(source, where, f"{len(knots)} increasing knots x expected with as many values y, got "
                    f"{len(values)}", _REMEDY)
    if linear or function.tag == "PiecewiseLinearFunction" or len(knots) < 4:
        return float(np.interp(x, knots, values))
    from scipy.interpolate import CubicSpline

    return float(CubicSpline(knots, values)(np.clip(x, knots[0], knots[-1])))


def _function_value(source: str, function: ElementTree.Element, x: float, where: str, error: type[InputError],
                    linear: bool, depth: int = 0) -> float:
    """An OpenSim function of one coordinate at ``x`` (``where``: the element that holds it)."""
    kind, where = function.tag, f"{where}/{function.tag}"
    if kind == "MultiplierFunction":
        inner = function.find("function")
        if inner is None or len(inner) == 0 or depth >= _MAX_NESTING:
            raise error(source, where, f"has no function (or more than {_MAX_NESTING} nested)", _REMEDY)
        scale = _element_numbers(source, function, "scale", "1", where, error, count=1)[0]
        return float(scale) * _function_value(source, inner[0], x, where, error, linear, depth + 1)
    if kind == "Constant":
        return float(_element_numbers(source, function, "value", "0", where, error, count=1)[0])
    if kind == "LinearFunction":
        slope, intercept = _element_numbers(source, function, "coefficients", "1 0", where, error, count=2)
        return float(slope * x + intercept)
    if kind in _SPLINES:
        return _spline_value(source, function, x, where, error, linear)
    raise error(source, where, "is a function type gaitexport does not evaluate", _REMEDY)


def spatial_transform(source: str, joint: ElementTree.Element, coordinates: dict[str, float],
                      error: type[InputError], linear_splines: bool = False) -> np.ndarray:
    """A joint's child frame in its parent frame by its ``TransformAxis`` functions, (4, 4).

    Parameters
    ----------
    source : str
    joint : Element
        The joint (its ``TransformAxis`` elements; none: the identity).
    coordinates : dict of str to float
        Coordinate values (radians or metres); a coordinate not given is 0.
    error : InputError subclass
    linear_splines : bool
        Interpolate splines linearly between their knots (the chain's geometry of a capture:
        :func:`gaitexport.capture.mot.read_osim_skeleton`) instead of by cubic splines.

    Returns
    -------
    (4, 4) float array
        Rotations (radians) in their axes' order, translations (metres) along their unit axes.
    """
    axes = {axis.get("name"): axis for axis in joint.iter("TransformAxis")}
    turn, translation = np.eye(3), np.zeros(3)
    for name in (*_ROTATIONS, *_TRANSLATIONS):
        axis = axes.get(name)
        functions = [child for child in axis if child.tag in _FUNCTIONS or child.get("name") == "function"] \
            if axis is not None else []
        if not functions:
            continue
        where = f"{joint.get('name')}/TransformAxis[{name}]"
        names = (axis.findtext("coordinates") or "").split()
        value = _function_value(source, functions[0], coordinates.get(names[0], 0.0) if names else 0.0, where,
                                error, linear_splines)
        direction = vector(source, axis, "axis", where, error)
        norm = np.linalg.norm(direction)
        if not norm > 0:
            raise error(source, f"{where}/axis", f"a {name[:-1]} axis of zero length", _REMEDY)
        if name in _ROTATIONS:
            turn = turn @ rotation_about(direction, value)
        else:
            translation = translation + value * direction / norm
    return transform(turn, translation)
