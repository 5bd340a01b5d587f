"""The documentation follows the code: the README one sitting long with its two commands, the pages it
links to present, the generated formats tables what the package's tables give, and every dotted
``gaitexport.…`` name cited in the code's docstrings and the docs a name that exists."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gaitexport

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(gaitexport.__file__).parent
DOCS = ROOT / "docs"
CITED = re.compile(r"\bgaitexport(?:\.[A-Za-z_][A-Za-z0-9_]*)+")


def test_the_readme_is_read_in_one_sitting_and_keeps_its_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250
    assert max(len(line) for line in lines) <= 120
    text = "\n".join(lines)
    assert 'python -m pip install . && gaitexport fixtures/lucy.glb --step 35 --spacing 4' in text
    assert 'python -m pip install ".[test]" && python -m pytest -q' in text


def test_every_relative_link_of_the_readme_and_the_docs_resolves():
    pages = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
    assert len(pages) >= 6
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if not re.match(r"[a-z]+:", target) and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not broken, broken


def test_the_formats_page_lists_what_the_tables_hold():
    done = subprocess.run([sys.executable, str(DOCS / "make_formats.py"), "--check"], cwd=ROOT)
    assert done.returncode == 0, "docs/formats.md is stale: run python docs/make_formats.py"


def _exists(name: str) -> bool:
    """Whether a dotted name is a module of the package or a name inside one (attributes of a class too)."""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        module = ".".join(parts[:split])
        try:
            found = importlib.import_module(module)
        except ImportError:
            continue
        for attribute in parts[split:]:
            if not hasattr(found, attribute):
                return False
            found = getattr(found, attribute)
        return True
    return False


def _citations() -> list[tuple[str, str]]:
    files = [*PACKAGE.rglob("*.py"), ROOT / "README.md", *DOCS.glob("*.md")]
    return sorted({(str(path.relative_to(ROOT)), name.rstrip(".")) for path in files
                   for name in CITED.findall(path.read_text(encoding="utf-8"))})


@pytest.mark.parametrize("where, name", _citations())
def test_every_cited_name_exists(where, name):
    assert _exists(name), f"{where} cites {name}, which the package does not have"


ROOMS = "|".join(sorted(path.parent.name for path in PACKAGE.glob("*/__init__.py")))
MODULE_PATH = re.compile(rf"`(?:gaitexport/)?((?:{ROOMS})/[a-z_]+\.py|[a-z_]+\.py)`")


def test_every_module_file_the_docs_name_exists():
    """Module files named in the docs (``method/feet.py``, ``gaitexport/pipeline.py``, ``units.py``) are
    the package's, or the repository's own (``docs/make_formats.py``, ``fixtures/…``, ``tests/…``)."""
    missing = []
    for page in [ROOT / "README.md", *DOCS.glob("*.md")]:
        for name in MODULE_PATH.findall(page.read_text(encoding="utf-8")):
            if not any((base / name).is_file() for base in (PACKAGE, ROOT, DOCS, ROOT / "tests", ROOT / "fixtures",
                                                              ROOT / "benchmarks")):
                missing.append(f"{page.name}: {name}")
    assert not missing, missing


def test_the_angle_study_prints_the_figures_validation_quotes():
    """``docs/angles_study.py`` measures the shipped code; the figures of validation.md's "Where the angles'
    error comes from" are what it prints (the knee at the strike, planned, from the loop alone and the
    walks' own, each walk's own loop, the strikes' and foot offs' settling, point 2, the hip-ankle distance)."""
    run = subprocess.run([sys.executable, str(DOCS / "angles_study.py")], capture_output=True, text=True, timeout=300,
                         check=True)
    lines = run.stdout.splitlines()
    at_strike = {line.split()[-1] if not line.endswith("alone") else "loop": line.split()[0] for line in lines[2:5]}
    section = (DOCS / "validation.md").read_text(encoding="utf-8").split("### Where the angles' error comes from")[1]
    section = " ".join(section.split("\n### ")[0].split())
    assert f"generated knee is {at_strike['plan']}° at its strike where the walks' own is {at_strike['measured']}°" in section
    assert f"loop alone (the poulaine, without the plan's corrections) gives {at_strike['loop']}°" in section
    own = re.search(r"own strike: ([\d.]+) deg", run.stdout).group(1)
    strike = re.search(r"settled strike after the donors' \(loop phase\): mean ([\d.]+), ([\d.]+) to ([\d.]+), (\d+) of", run.stdout)
    off = re.search(r"foot off before the donors': mean ([\d.]+), ([\d.]+) to ([\d.]+)", run.stdout)
    point2 = re.search(r"donors' ([\d.]+), settled ([\d.]+), a walk's own ([\d.]+)", run.stdout)
    assert f"own fitted loop gives {own}°" in section
    assert (f"moves each strike {strike[1]} of the loop's phase after the donors' on average ({float(strike[2]):g} to "
            f"{strike[3]}; {strike[4]} of the 125 walks") in section
    assert f"each foot off {off[1]} before theirs ({off[2]} to {off[3]})" in section
    assert f"falls {point2[1]} after point 2 (a walk's own: {point2[3]}), the settled one {point2[2]}" in section
    generated, own_loop = (np.array(line.split()[:13], dtype=float) for line in lines[-2:])
    assert f"at most {generated.max():.3f} of the leg" in section and f"and {generated[6]:.3f} at it" in section
    assert f"at most {own_loop.max():.3f}" in section and f"and {own_loop[6]:.3f} at it" in section
