"""Model files on disk and in memory: bounded reading, the checksum, the limits of a fit.

What :mod:`skgp_ehsi.persistence` needs to read a model file without trusting it (every read is
bounded in size and nesting, every value checked for its type, every program held to the
limits a fit obeys) and to write one safely (a new file of an unpredictable name, flushed,
synced and renamed over the target, which keeps its permissions). Any problem is a
:class:`ModelFileError` that names it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import tempfile
from typing import Any

import numpy as np

from ..gp.parse import ExpressionSyntaxError, parse
from ..gp.primitives import FunctionSet
from ..gp.program import Program

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "MAX_DIMENSION", "MAX_FILE_BYTES", "MAX_NESTING",
           "MAX_PROGRAM_NODES", "ModelFileError", "all_str", "bounded_program", "checksum",
           "feature_names_in", "finite", "read_bounded", "read_document", "require",
           "write_atomically"]

FORMAT_NAME = "skgp_ehsi.model"
#: Version of the file layout; files of a newer layout are refused rather than misread.
FORMAT_VERSION = 1
#: Largest model file read, in bytes: a fitted model of the largest program a file may hold
#: (``MAX_PROGRAM_NODES``) is far smaller, and a bound keeps a device or a huge file out.
MAX_FILE_BYTES = 16 * 2**20
#: Deepest JSON nesting read: a model file nests 4 levels; the bound keeps the parser's
#: recursion (and its RecursionError) out of reach.
MAX_NESTING = 16
#: Largest program a file may hold, whatever its own ``max_size`` says: beyond any fit's
#: reach with the default ``max_depth=20`` and cheap to evaluate.
MAX_PROGRAM_NODES = 10_000
#: Most inputs, outputs and lags a file may declare (a fit on real records is far below).
MAX_DIMENSION = 10_000


class ModelFileError(ValueError):
    """A model file that is not complete, not of this format, or altered since it was written."""


def _canonical(payload: dict) -> bytes:
    # Sorted keys, no spaces, repr floats: the same content always gives the same bytes.
    return json.dumps(
        payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    ).encode("utf-8")


def checksum(payload: dict) -> str:
    """SHA-256 of the canonical form of a model file's payload."""
    return hashlib.sha256(_canonical(payload)).hexdigest()


def require(mapping: Any, key: str, kind, where: str):
    if not isinstance(mapping, dict) or key not in mapping:
        raise ModelFileError(f"The model file lacks {where}{key!r}.")
    value = mapping[key]
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ModelFileError(f"{where}{key!r} in the model file has the wrong type.")
    return value


def _nesting(text: str) -> int:
    """The deepest bracket nesting of JSON text, outside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def read_document(text: str) -> dict:
    if not isinstance(text, str):
        raise TypeError(f"Model text must be a str, got {type(text).__name__}.")
    if len(text) > MAX_FILE_BYTES:
        raise ModelFileError(
            f"The model file has {len(text)} characters, more than a model file holds "
            f"({MAX_FILE_BYTES})."
        )
    if _nesting(text) > MAX_NESTING:
        raise ModelFileError(
            f"The model file nests deeper than {MAX_NESTING} levels; a model file nests 4."
        )
    try:
        document = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ModelFileError(
            f"The model file is not complete JSON (truncated or corrupted?): {exc}."
        ) from None
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise ModelFileError(f"Not a skgp_ehsi model file (no format {FORMAT_NAME!r}).")
    version = require(document, "format_version", int, "")
    if version < 1:
        raise ModelFileError(f"The model file has format version {version}; versions start at 1.")
    if version > FORMAT_VERSION:
        raise ModelFileError(
            f"The model file has format version {version}; this skgp_ehsi reads versions up to "
            f"{FORMAT_VERSION}. Upgrade skgp_ehsi to load it."
        )
    payload = require(document, "payload", dict, "")
    expected = require(document, "sha256", str, "")
    try:
        actual = checksum(payload)
    except ValueError as exc:  # e.g. NaN or Infinity smuggled into the payload
        raise ModelFileError(f"The model file's content is not canonical JSON: {exc}.") from None
    if actual != expected:
        raise ModelFileError(
            "The model file's checksum does not match its content: it was modified or "
            f"corrupted after it was written (sha256 {actual[:12]}..., file says "
            f"{expected[:12]}...)."
        )
    return payload


def bounded_program(text: Any, names: Any, functions: Any, settings: dict) -> Program:
    """The program of an expression, held to the limits a fit with ``settings`` obeys."""
    if not isinstance(text, str) or not all_str(names) or not all_str(functions):
        raise ModelFileError("The model file's expression, names or function set are not text.")
    # A program has fewer nodes than its text has characters + 1: the bound is a cheap first
    # check before the parser does any work.
    if len(text) > 40 * MAX_PROGRAM_NODES:
        raise ModelFileError(f"The model file's expression is longer than {MAX_PROGRAM_NODES} "
                             "nodes could be.")
    try:
        program = parse(text, names, FunctionSet.from_names(functions))
    except (ExpressionSyntaxError, ValueError, TypeError) as exc:
        raise ModelFileError(f"The model file's expression cannot be read: {exc}") from None
    max_size = settings.get("max_size")
    limit = MAX_PROGRAM_NODES if max_size is None else min(MAX_PROGRAM_NODES, max_size)
    # The reported program may carry the two nodes of its scaling beyond the evolved tree.
    if program.size > limit + 4:
        raise ModelFileError(
            f"The model file's program has {program.size} nodes, more than its max_size "
            f"({max_size}) and the file limit ({MAX_PROGRAM_NODES}) allow."
        )
    if program.depth > settings["max_depth"] + 2:
        raise ModelFileError(
            f"The model file's program is {program.depth} levels deep, beyond its max_depth "
            f"({settings['max_depth']})."
        )
    return program


def all_str(values: Any) -> bool:
    return isinstance(values, list) and all(isinstance(v, str) for v in values)


def finite(value: float, name: str) -> float:
    if not math.isfinite(value):
        raise ModelFileError(f"The model file's {name} is not finite.")
    return value


def feature_names_in(model: dict, n_features: int):
    feature_names = model.get("feature_names_in")
    if feature_names is not None and (
        not all_str(feature_names) or len(feature_names) != n_features
    ):
        raise ModelFileError("The model file's feature names do not match n_features_in.")
    return None if feature_names is None else np.asarray(feature_names, dtype=object)


def write_atomically(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` so that no reader ever sees a partial file.

    A link is written through (its target is replaced, the link stays); a target that exists
    and is not a regular file (a device, a folder, a pipe) is refused with ``ValueError``.
    """
    path = os.path.realpath(path)
    if os.path.exists(path) and not os.path.isfile(path):
        raise ValueError(f"{path} exists and is not a regular file; a model is saved as a "
                         "file of its own.")
    folder = os.path.dirname(path)
    # A new file of a name nobody can predict, created exclusively (O_EXCL) beside the target:
    # nothing planted in advance can redirect the write.
    descriptor, temporary = tempfile.mkstemp(
        dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, _mode_for(path))
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def _mode_for(path: str) -> int:
    """The target's permissions if it exists, else what ``open(path, "w")`` would give."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def read_bounded(path: str) -> str:
    """The UTF-8 text of the regular file ``path``, at most ``MAX_FILE_BYTES`` of it."""
    path = os.fspath(path)
    try:
        info = os.stat(path)  # follows links: a link to a device is a device
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the model file ({exc.strerror}).") from None
    if not stat.S_ISREG(info.st_mode):
        raise ModelFileError(f"{path}: not a regular file.")
    if info.st_size > MAX_FILE_BYTES:
        raise ModelFileError(f"{path}: {info.st_size} bytes, more than a model file holds "
                             f"({MAX_FILE_BYTES}).")
    try:
        with open(path, "rb") as stream:
            # Read one byte past the bound: a file that grew after the stat is caught too.
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the model file ({exc.strerror}).") from None
    if len(data) > MAX_FILE_BYTES:
        raise ModelFileError(f"{path}: more than {MAX_FILE_BYTES} bytes.")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelFileError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}), "
                             "so not a model file.") from None
    return text
