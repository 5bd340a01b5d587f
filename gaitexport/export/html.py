"""A walk to look at in a browser (.html): one self-contained page, no DCC tool, no network.

The page inlines the walk's glb (base64, made by :func:`gaitexport.export.gltf.build_gltf` in
memory, or the user's character walking), three.js with its GLTFLoader and OrbitControls (``data/viewer/three-viewer.min.js``,
MIT; see the NOTICE there) and gaitexport's viewer (``data/viewer/viewer.js``): it plays the walk
in a loop — bones, poulaines, a ground grid, the camera travelling with the pelvis, orbit with the
mouse — and shows the hypothesis record in a collapsible panel. ``#t=<seconds>`` after the file's
address shows the walk at that time, paused. ``<body data-status>`` becomes ``ready`` once the walk
is loaded, ``error`` on any error (what the headless-browser test reads).

three.js's copyright and MIT licence (``data/viewer/LICENSE.three.txt``, the package's own file)
are in the page, in a comment at the head of its script, as the licence asks of every copy. The
header (the title, the time, the status, the record's toggle) is one row of boxes that wraps, so that
no box covers another at any title length or window width.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from ..io.writing import atomic_write_text
from ..method.motion import Motion
from ..resources import DATA_DIR

__all__ = ["write_html", "page", "VIEWER_DIR"]

VIEWER_DIR = DATA_DIR / "viewer"
THREE = "three.js r187 (npm three@0.187.0): its core, GLTFLoader and OrbitControls, bundled"
"""What ``data/viewer/three-viewer.min.js`` is (its NOTICE says how it was built)."""
_STYLE = """
html, body { margin: 0; height: 100%; font: 14px system-ui, sans-serif; color: #222; }
#view { display: block; width: 100%; height: 100%; }
#hud { position: absolute; top: 8px; left: 8px; right: 8px; display: flex; flex-wrap: wrap; align-items: flex-start;
       gap: 8px; pointer-events: none; }
#hud > * { pointer-events: auto; background: rgba(255, 255, 255, 0.85); padding: 4px 8px; border-radius: 4px;
           box-sizing: border-box; }
#info { flex: 1 1 16em; min-width: 0; overflow-wrap: anywhere; }
#title { font-weight: 600; }
#record { flex: 0 1 auto; margin-left: auto; max-width: 45%; max-height: calc(100vh - 24px); overflow: auto; }
#record pre { font-size: 11px; }
"""


def _script(text: str) -> str:
    """A script's text made safe inside <script> (no closing tag can end it early)."""
    return text.replace("</", "<\\/")


def _title(walk: Motion, record: dict[str, Any]) -> str:
    h = record["hypotheses"]
    return (f"{walk.target.skeleton.name}: step {h['step_cm']:.1f} cm, spacing {h['spacing_cm']:.1f} cm, "
            f"speed {walk.retargeted.speed:.2f} m/s, {walk.cycles} cycle{'s' if walk.cycles > 1 else ''}")


def _glb(walk: Motion, record: dict[str, Any]) -> bytes:
    """The walk's .glb, in memory (:func:`gaitexport.export.gltf.build_gltf`, packed as ``write_gltf`` packs it):
    on the user's character when the target is one (:func:`gaitexport.export.character_gltf.build_character_gltf`)."""
    import pygltflib

    from .gltf import build_gltf

    if walk.target.rig is not None:
        from .character_gltf import build_character_gltf, glb_bytes

        return glb_bytes(*build_character_gltf(walk, record))

    document, data = build_gltf(walk, record)
    document.buffers.append(pygltflib.Buffer(byteLength=len(data)))
    document.set_binary_blob(data)
    return b"".join(document.save_to_bytes())


def _three() -> str:
    """three.js's bundle, its copyright and licence text in a comment at its head."""
    licence = (VIEWER_DIR / "LICENSE.three.txt").read_text(encoding="utf-8").strip()
    return f"/*! {THREE}.\n\n{licence}\n*/\n" + (VIEWER_DIR / "three-viewer.min.js").read_text(encoding="utf-8")


def page(walk: Motion, record: dict[str, Any]) -> str:
    """The page's HTML text (see the module docstring)."""
    title = html.escape(_title(walk, record))
    glb = base64.b64encode(_glb(walk, record)).decode("ascii")
    three = _three()
    viewer = (VIEWER_DIR / "viewer.js").read_text(encoding="utf-8")
    record_text = html.escape(json.dumps(record, indent=1, sort_keys=True))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:; connect-src data: blob:">
<meta name="generator" content="gaitexport {html.escape(str(record['gaitexport']))}">
<title>{title}</title>
<style>{_STYLE}</style>
</head>
<body data-status="loading" data-leg="{walk.target.skeleton.leg_length:.6f}">
<canvas id="view"></canvas>
<div id="hud"><div id="info"><span id="title">{title}</span> <span id="time"></span> <span id="status">loading</span></div>
<details id="record"><summary>Hypothesis record (JSON)</summary><pre>{record_text}</pre></details></div>
<script type="application/octet-stream" id="walk-glb">{glb}</script>
<script>{_script(three)}</script>
<script>{_script(viewer)}</script>
</body>
</html>
"""


def write_html(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk's browser view, atomically; the file written."""
    return [atomic_write_text(Path(path), page(walk, record))]
