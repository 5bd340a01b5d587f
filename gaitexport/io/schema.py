"""Checking documents against the shipped JSON Schemas (``schemas/*.schema.json``).

Every document gaitexport reads — a skeleton descriptor, a walk database, the record embedded in
an asset — is checked on every load, whatever its hash says: a file edited with a recomputed
hash is still untrusted. The one exception is the embedded default database's content as shipped,
known by the id pinned in the code (:data:`~gaitexport.resources.DEFAULT_DATABASE_ID`, held to the
file and the schema by the tests): it is not checked again in every process. The validator is
jsonschema-rs (compiled, about 250 times faster than the pure-Python ``jsonschema`` on a database:
2 ms for 65 walks), so that the check costs little even for databases of thousands of walks.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from itertools import islice
from typing import Any

from ..errors import InputError
from ..resources import load_schema

__all__ = ["check_document", "json_pointer"]

_MAX_ERRORS = 1000
"""Errors collected before the first in document order is reported (bounds the work on a bad file)."""


@lru_cache(maxsize=None)
def _validator(name: str, derive: Callable[[dict[str, Any]], dict[str, Any]] | None = None) -> Any:
    import jsonschema_rs  # deferred: only reading and writing documents needs it

    schema = load_schema(name)
    return jsonschema_rs.validator_for(derive(schema) if derive else schema)


def json_pointer(path: Any) -> str:
    """A JSON pointer (``/walks/0/step_m``) from a sequence of keys and indices."""
    return "/" + "/".join(str(part).replace("~", "~0").replace("/", "~1") for part in path)


def _kind(error: Any) -> str:
    """The error's kind (``"Minimum"``, ``"Type"``, ...): jsonschema-rs before 0.41 names its classes
    ``ValidationErrorKind_Minimum``."""
    return type(error.kind).__name__.removeprefix("ValidationErrorKind_")


def _specific(error: Any) -> Any:
    """The most specific error under a oneOf/anyOf: the branch that fails deepest, not on its type."""
    while True:
        context = getattr(error.kind, "context", None)
        if not context:
            return error
        candidates = [e for branch in context for e in branch]
        preferred = [e for e in candidates if _kind(e) != "Type"] or candidates
        if not preferred:
            return error
        error = max(preferred, key=lambda e: len(e.instance_path))


def _message(error: Any) -> str:
    """The error in plain words: limits as the user wrote them, other messages as the validator says."""
    name = _kind(error)
    limit = getattr(error.kind, "limit", None)
    if name == "ExclusiveMinimum":
        return f"{error.instance!r} is not greater than {limit!r}"
    if name == "Minimum":
        return f"{error.instance!r} is less than {limit!r}"
    if name == "Maximum":
        return f"{error.instance!r} is more than {limit!r}"
    if name == "ExclusiveMaximum":
        return f"{error.instance!r} is not less than {limit!r}"
    return error.message if len(error.message) <= 200 else error.message[:197] + "..."


def check_document(document: Any, schema: str, source: str, error: type[InputError] = InputError,
                   remedy: str | None = None, derive: Callable[[dict[str, Any]], dict[str, Any]] | None = None) -> None:
    """Check a document against a shipped schema (or one derived from it).

    Parameters
    ----------
    document : any
        The parsed JSON.
    schema : str
        The schema's name (``"database"``, ``"skeleton"``, ``"hypothesis"``).
    source : str
        The file the document came from, for the message.
    error : subclass of InputError
        The error to raise.
    remedy : str, optional
        What to do (default: fix the file against the schema).
    derive : callable, optional
        A module-level function turning the shipped schema into the one to check against (compiled
        once per function): e.g. the database's walks without the members a container keeps elsewhere.

    Raises
    ------
    InputError (or ``error``)
        The first error in document order (of the first ``_MAX_ERRORS``), with its JSON pointer.
    """
    try:
        found = sorted(islice(_validator(schema, derive).iter_errors(document), _MAX_ERRORS),
                       key=lambda e: [str(part) for part in e.instance_path])
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:  # values no JSON schema can hold
        raise error(source, "-", f"not a valid {schema} document ({type(exc).__name__})",
                    remedy or f"fix it (see schemas/{schema}.schema.json)") from None
    if not found:
        return
    found = _specific(found[0])
    raise error(source, json_pointer(found.instance_path), _message(found),
                remedy or f"fix it (see schemas/{schema}.schema.json)")
