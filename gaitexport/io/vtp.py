"""OpenSim's bone meshes: VTK XML PolyData (``.vtp``), ASCII format, read and written with the
standard library.

The files OpenSim ships hold one ``<Piece>`` with ``<Points>`` (a ``DataArray`` of 3 components)
and ``<Polys>`` (``connectivity`` and ``offsets`` arrays), in ``format="ascii"``; polygons of more
than three corners are fanned into triangles. Binary and appended formats, strips and
document type declarations are refused with one line (a DTD could declare entities). Sizes are
bounded: the file (:data:`MAX_BYTES`) and the counts it declares (:data:`MAX_POINTS`).

:func:`vtp_text` writes the same form: one ``<Piece>``, its points (``Float64``, metres, at the
resolution of :data:`gaitexport.units.LENGTH_DECIMALS`) and its triangles as ``Polys``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from ..errors import SkeletonError
from ..units import LENGTH_DECIMALS, quantised
from .files import read_xml
from .numbers import parse_numbers

__all__ = ["read_vtp", "vtp_text", "MAX_BYTES", "MAX_POINTS"]

MAX_BYTES = 64 * 1024 * 1024
"""Largest .vtp file read, bytes (a 10^5-vertex bone in ASCII is about 10 MB)."""
MAX_POINTS = 2_000_000
"""Largest number of points or polygons a .vtp may declare."""
_REMEDY = "give an ASCII VTK PolyData bone mesh (.vtp) as OpenSim ships them, or .obj/.stl/.ply"


def _array(path: Path, array: ElementTree.Element | None, name: str, dtype: type) -> np.ndarray:
    if array is None:
        raise SkeletonError(path, name, "missing", _REMEDY)
    if array.get("format", "ascii") != "ascii":
        raise SkeletonError(path, name, f"format {array.get('format')!r} is not read (only ascii)",
                            "save the mesh as ASCII VTK XML, or export it as .stl/.ply")
    values = parse_numbers(array.text or "", path, name, SkeletonError, _REMEDY)
    if dtype is int:
        if np.any(values != np.round(values)) or np.any(values < 0) or np.any(values > 2**53):
            raise SkeletonError(path, name, "holds a value that is not a non-negative integer (of at most 2^53)",
                                _REMEDY)
        return values.astype(np.int64)
    return values


def _triangles(path: Path, connectivity: np.ndarray, offsets: np.ndarray, n_points: int) -> np.ndarray:
    if len(offsets) == 0 or np.any(np.diff(np.r_[0, offsets]) < 3) or offsets[-1] != len(connectivity):
        raise SkeletonError(path, "Polys/offsets", "do not cut the connectivity into polygons of 3 or more corners",
                            _REMEDY)
    if np.any(connectivity >= n_points):
        raise SkeletonError(path, "Polys/connectivity", f"names a point beyond the {n_points} points", _REMEDY)
    starts = np.r_[0, offsets[:-1]]
    fans = [np.stack([np.full(end - start - 2, connectivity[start]), connectivity[start + 1:end - 1],
                      connectivity[start + 2:end]], axis=1) for start, end in zip(starts, offsets)]
    return np.vstack(fans)


def _piece(path: Path) -> ElementTree.Element:
    root = read_xml(path, "an OpenSim bone mesh (.vtp, VTK PolyData)", SkeletonError, MAX_BYTES)
    if root.tag != "VTKFile" or root.get("type") != "PolyData":
        raise SkeletonError(path, "-", "not a VTK PolyData file", _REMEDY)
    pieces = root.findall("PolyData/Piece")
    if len(pieces) != 1:
        raise SkeletonError(path, "PolyData", f"{len(pieces)} pieces (one is read)", _REMEDY)
    return pieces[0]


def _declared(path: Path, piece: ElementTree.Element, name: str) -> int:
    try:
        count = int(piece.get(name, "0"))
    except ValueError:
        raise SkeletonError(path, f"Piece/{name}", "is not an integer", _REMEDY) from None
    if not 0 <= count <= MAX_POINTS:
        raise SkeletonError(path, f"Piece/{name}", f"{count} is outside 0-{MAX_POINTS}", "decimate the mesh")
    return count


def read_vtp(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The surface of an ASCII VTK XML PolyData file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    vertices : (n, 3) float array
        In the file's unit (OpenSim: metres, the body's frame).
    faces : (m, 3) int array
        Triangles (polygons fanned).

    Raises
    ------
    SkeletonError
        Missing, too large, not XML, not ASCII PolyData, counts that disagree with the data,
        indices out of range, no polygons.
    """
    path = Path(path)
    if not path.is_file():
        raise SkeletonError(path, "-", "no such file", "check the path")
    piece = _piece(path)
    n_points, n_polys = _declared(path, piece, "NumberOfPoints"), _declared(path, piece, "NumberOfPolys")
    if _declared(path, piece, "NumberOfStrips"):
        raise SkeletonError(path, "Strips", "triangle strips are not read", "save the mesh as polygons")
    points = _array(path, piece.find("Points/DataArray"), "Points", float)
    if len(points) != 3 * n_points:
        raise SkeletonError(path, "Points", f"{len(points)} numbers for {n_points} points of 3 coordinates", _REMEDY)
    arrays = {a.get("Name"): a for a in piece.findall("Polys/DataArray")}
    connectivity = _array(path, arrays.get("connectivity"), "Polys/connectivity", int)
    offsets = _array(path, arrays.get("offsets"), "Polys/offsets", int)
    if n_points == 0 or n_polys == 0 or len(offsets) != n_polys:
        raise SkeletonError(path, "Polys", f"{len(offsets)} polygons listed for {n_polys} declared, "
                            f"on {n_points} points", _REMEDY)
    return points.reshape(-1, 3), _triangles(path, connectivity, offsets, n_points)


def vtp_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A triangle mesh as ASCII VTK XML PolyData, the form :func:`read_vtp` and OpenSim read.

    Parameters
    ----------
    vertices : (n, 3) float array
        Metres (written to :data:`~gaitexport.units.LENGTH_DECIMALS` decimals).
    faces : (m, 3) int array
        Triangles, indices into ``vertices``.

    Returns
    -------
    str
        The file's text (the same arrays give the same text).
    """
    points = quantised(np.asarray(vertices, dtype=float), LENGTH_DECIMALS)
    triangles = np.asarray(faces, dtype=np.int64)
    rows = "\n".join(" ".join(f"{value:.{LENGTH_DECIMALS}f}" for value in point) for point in points)
    connectivity = "\n".join(" ".join(str(index) for index in face) for face in triangles)
    offsets = " ".join(str(3 * (k + 1)) for k in range(len(triangles)))
    return (f'<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">\n<PolyData>\n'
            f'<Piece NumberOfPoints="{len(points)}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" '
            f'NumberOfPolys="{len(triangles)}">\n<Points>\n'
            f'<DataArray type="Float64" NumberOfComponents="3" format="ascii">\n{rows}\n</DataArray>\n</Points>\n'
            f'<Polys>\n<DataArray type="Int64" Name="connectivity" format="ascii">\n{connectivity}\n</DataArray>\n'
            f'<DataArray type="Int64" Name="offsets" format="ascii">\n{offsets}\n</DataArray>\n</Polys>\n'
            '</Piece>\n</PolyData>\n</VTKFile>\n')
