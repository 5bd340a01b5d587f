"""One exception hierarchy for everything gaitexport reports to a user.

Every user-facing error names the file, the field and the way out, so that the command
line can print one line::

    gaitexport: error: <file>: <field>: <what went wrong>; <what to do>

Anything that is not a :class:`GaitExportError` is a bug and keeps its traceback.
"""

from __future__ import annotations

import re

__all__ = [
    "GaitExportError",
    "InputError",
    "CaptureError",
    "SkeletonError",
    "HypothesisError",
    "SolveError",
    "ExportError",
    "DatabaseError",
]


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")
"""Characters that end or hide a line on a terminal: C0 and C1 controls, Unicode's line separators."""


class GaitExportError(Exception):
    """A problem the user can fix: bad input, an impossible hypothesis, an unwritable output.

    Parameters
    ----------
    source : str
        The file (or command-line option) the problem is in; ``"-"`` when there is none.
    field : str
        The field, label, parameter or JSON path that is wrong; ``"-"`` when there is none.
    problem : str
        What went wrong, in the user's terms.
    remedy : str
        What to do instead.
    """

    def __init__(self, source: str, field: str, problem: str, remedy: str) -> None:
        self.source = _printable(str(source))
        self.field = _printable(str(field))
        self.problem = _printable(problem)
        self.remedy = _printable(remedy)
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as the single line the command line prints (without the prefix).

        ``source: field: problem; remedy``, without the source or the field when it is ``"-"`` or empty.
        """
        places = [part for part in (self.source, self.field) if part not in ("-", "")]
        return ": ".join([*places, f"{self.problem}; {self.remedy}"])


def _printable(text: str) -> str:
    """``text`` with its control characters escaped (a newline as ``\\n``): what a hostile file puts in a
    message (a JSON key, a label, a file name) cannot break its one line."""
    return _CONTROL.sub(lambda match: match.group().encode("unicode_escape").decode("ascii"), text)


class InputError(GaitExportError):
    """A file or option that cannot be read or does not hold what it should."""


class CaptureError(InputError):
    """A motion capture (C3D, BVH, .mot) that gives no usable gait cycle."""


class DatabaseError(InputError):
    """A walk database that is corrupt, of another version or fails its schema."""


class SkeletonError(InputError):
    """A target skeleton that cannot be built (missing bones, impossible lengths)."""


class HypothesisError(GaitExportError):
    """A locomotor hypothesis the skeleton cannot honour (unreachable step, stance too deep)."""


class SolveError(GaitExportError):
    """The inverse kinematics could not meet its tolerance."""


class ExportError(GaitExportError):
    """An asset that cannot be written."""
