"""Seeded mutations of capture files, and the reader pipelines the fuzz tests drive.

Every mutation takes the file's bytes and a ``numpy.random.Generator`` and returns new bytes, so a
case is fully determined by (source file, mutation, seed).
"""

from __future__ import annotations

import re
import struct
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gaitexport.capture.bvh import bvh_trial
from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.foot_pitch import foot_member
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps
from gaitexport.capture.members import angles_members
from gaitexport.capture.mot import mot_trial, read_osim_skeleton
from gaitexport.capture.trc import read_trc
from gaitexport.errors import GaitExportError
from gaitexport.model.poulaine import PHASE_SAMPLES

from fuzzing import time_bound

LABELS = builtin_maps()
HOSTILE_NUMBERS = ["nan", "inf", "-inf", "1e300", "-1e300", "0", "-1", "1e-300", "abc", "1e999", "99999999999999999999"]
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def bit_flips(data: bytes, rng: np.random.Generator) -> bytes:
    """Flip 1 to 16 random bits."""
    out = bytearray(data)
    for position in rng.integers(0, len(out) * 8, size=int(rng.integers(1, 17))):
        out[position // 8] ^= 1 << (position % 8)
    return bytes(out)


def truncation(data: bytes, rng: np.random.Generator) -> bytes:
    """Cut the file at a random byte."""
    return data[: int(rng.integers(0, len(data)))]


def random_span(data: bytes, rng: np.random.Generator) -> bytes:
    """Overwrite 1 to 64 consecutive bytes with random ones."""
    out = bytearray(data)
    start = int(rng.integers(0, len(out)))
    length = min(int(rng.integers(1, 65)), len(out) - start)
    out[start : start + length] = rng.integers(0, 256, size=length, dtype=np.uint8).tobytes()
    return bytes(out)


def hostile_number(data: bytes, rng: np.random.Generator) -> bytes:
    """Replace 1 to 3 numbers of a text file by NaN, inf, huge, zero, negative or a word."""
    matches = list(_NUMBER.finditer(data))
    if not matches:
        return data
    out = data
    for index in sorted(rng.choice(len(matches), size=min(3, len(matches)), replace=False), reverse=True):
        match = matches[int(index)]
        word = HOSTILE_NUMBERS[int(rng.integers(len(HOSTILE_NUMBERS)))].encode()
        out = out[: match.start()] + word + out[match.end() :]
    return out


def line_edit(data: bytes, rng: np.random.Generator) -> bytes:
    """Delete, duplicate or cut short a random line of a text file."""
    lines = data.split(b"\n")
    k = int(rng.integers(len(lines)))
    action = int(rng.integers(3))
    if action == 0:
        del lines[k]
    elif action == 1:
        lines.insert(k, lines[k])
    else:
        lines[k] = lines[k][: len(lines[k]) // 2]
    return b"\n".join(lines)


def c3d_header_field(data: bytes, rng: np.random.Generator) -> bytes:
    """Set a C3D header word (points, analog, first/last frame, data block, rate, scale) to a hostile value."""
    out = bytearray(data)
    word = int(rng.choice([1, 2, 3, 4, 5, 8, 9]))  # 16-bit words; 7-8 scale (float), 10-11 rate (float)
    if word in (7, 8) and rng.random() < 0.5 or word == 9 and rng.random() < 0.7:
        offset = 6 * 2 if word != 9 else 10 * 2
        value = float(rng.choice([0.0, -1.0, np.nan, np.inf, 1e30, -1e30, 1e-30]))
        out[offset : offset + 4] = struct.pack("<f", value)
    else:
        offset = (word) * 2
        out[offset : offset + 2] = struct.pack("<H", int(rng.choice([0, 1, 0x7FFF, 0xFFFF, 0x8000])))
    return bytes(out)


def c3d_parameter_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    """Scribble over the parameter section (the blocks before the data)."""
    out = bytearray(data)
    data_block = struct.unpack("<H", data[16:18])[0] if len(data) >= 18 else 2
    end = min(len(out), max(520, (data_block - 1) * 512))
    for _ in range(int(rng.integers(1, 9))):
        position = int(rng.integers(512, end)) if end > 512 else int(rng.integers(0, len(out)))
        out[position] = int(rng.integers(256))
    return bytes(out)


BINARY_MUTATIONS: list[Callable[[bytes, np.random.Generator], bytes]] = [
    bit_flips, truncation, random_span, c3d_header_field, c3d_parameter_bytes,
]
TEXT_MUTATIONS: list[Callable[[bytes, np.random.Generator], bytes]] = [
    bit_flips, truncation, random_span, hostile_number, line_edit,
]


def _walks(trial) -> None:
    """The cycles of a trial and what the database keeps of each besides (foot, angles, arms), as db build does."""
    for cycle in extract_cycles(trial)[0]:
        foot_member(cycle, trial, PHASE_SAMPLES)
        angles_members(cycle, trial)


def c3d_pipeline(path: Path, companion: Path | None = None) -> None:
    _walks(joint_centres(read_c3d(path), LABELS))


def trc_pipeline(path: Path, companion: Path | None = None) -> None:
    _walks(joint_centres(read_trc(path), LABELS))


def bvh_pipeline(path: Path, companion: Path | None = None) -> None:
    _walks(bvh_trial(path, LABELS))


def mot_pipeline(path: Path, companion: Path | None = None) -> None:
    """``companion``: the (valid) .osim model."""
    _walks(mot_trial(path, read_osim_skeleton(companion)))


def osim_pipeline(path: Path, companion: Path | None = None) -> None:
    """``companion``: the (valid) .mot cycle."""
    _walks(mot_trial(companion, read_osim_skeleton(path)))


def run_case(pipeline: Callable[[Path, Path | None], None], path: Path, companion: Path | None = None,
             seconds: float = 5.0) -> str | None:
    """Run one case; None when it succeeded or ended in a GaitExportError, else what went wrong.

    Warnings are errors: a raw numpy warning on stderr is a failure of the reader.
    """
    try:
        with time_bound(seconds), warnings.catch_warnings():
            warnings.simplefilter("error")
            pipeline(path, companion)
    except GaitExportError as exc:
        if "\n" in str(exc):
            return f"multi-line message: {exc!r}"
        return None
    except Exception as exc:  # noqa: BLE001 - any other exception is the finding
        return f"{type(exc).__name__}: {exc}"
    return None


def chain_asf(folder: Path, bones: int, frames: int = 20) -> Path:
    """An Acclaim skeleton whose legs hang below a chain of ``bones`` short bones, and its motion: the AMC's path."""
    chain = [f"b{k}" for k in range(bones)]

    def bone(name: str, direction: str, length: float, dof: bool = True) -> list[str]:
        return ["begin", f"name {name}", f"direction {direction}", f"length {length}", "axis 0 0 0 XYZ",
                *(["dof rx ry rz"] if dof else []), "end"]

    lines = [":units", "length 0.45", "angle deg", ":root", "order TX TY TZ RX RY RZ", "axis XYZ", ":bonedata"]
    for name in chain:
        lines += bone(name, "0 1 0", 1e-4)
    for side, x in (("l", 1), ("r", -1)):
        lines += bone(f"{side}hipjoint", f"{x} -1 0", 2.0, False) + bone(f"{side}femur", "0 -1 0", 7.0)
        lines += bone(f"{side}tibia", "0 -1 0", 7.0) + bone(f"{side}foot", "0 -0.3 1", 2.0)
    lines += [":hierarchy", "begin", f"root {chain[0]}", *(f"{a} {b}" for a, b in zip(chain[:-1], chain[1:])),
              f"{chain[-1]} lhipjoint rhipjoint"]
    lines += [f"{side}{a} {side}{b}" for side in "lr" for a, b in (("hipjoint", "femur"), ("femur", "tibia"),
                                                                    ("tibia", "foot"))] + ["end"]
    (folder / "chain.asf").write_text("\n".join(lines) + "\n")
    motion = [":DEGREES"]
    for frame in range(1, frames + 1):
        motion += [str(frame), f"root 0 17 {frame} 0 0 0", *(f"{name} 0 0 {frame}" for name in chain),
                   *(f"{side}{b} 1 2 3" for side in "lr" for b in ("femur", "tibia", "foot"))]
    (folder / "chain_120.amc").write_text("\n".join(motion) + "\n")
    return folder / "chain_120.amc"
