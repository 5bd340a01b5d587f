"""Numbers read back from a command's report, for comparisons within a tolerance: a length printed
to 0.01 cm may sit a fraction of a micrometre from printing as its neighbour on another processor."""

import re


def printed_cm(report: str, label: str) -> float:
    """The first length after ``label`` (its words separated by any spaces: ``"femur left"``,
    ``"hip spacing"``) printed as ``N.NN cm`` in ``report``, centimetres."""
    pattern = r"\s+".join(map(re.escape, label.split())) + r"\s+(-?\d+(?:\.\d+)?) cm\b"
    found = re.search(pattern, report)
    assert found, f"no {label!r} length in the report:\n{report}"
    return float(found.group(1))
