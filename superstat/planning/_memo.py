"""The planner's pseudo-true values kept on disk, so a second run does not recompute them.

:func:`superstat.planning.estimands.pseudo_true` at one ``(r, t, method,
fraction, q)`` looks up the mean-field law (one integration per ``r`` for the
exact scheme, ``t / f`` steps of the batch map) and fits the three models to
it: about a second per candidate time on a CPU, and the planner tries
several. The values are pure functions of those five numbers and of the
planner's code, so they are stored in one JSON file in the folder that
:func:`superstat.enable_compilation_cache` turns on (nothing is stored when it
is off). The file's name carries a digest of the planning and theory modules'
source and of the numerical libraries' versions: a changed formula or library
starts a new file instead of reading stale values.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tempfile
import warnings
from pathlib import Path

__all__ = ["lookup", "store", "memo_path"]


@functools.lru_cache(maxsize=1)
def _digest() -> str:
    import jax
    import numpy
    import scipy

    from superstat._version import __version__

    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for sub in ("planning", "theory"):
        for p in sorted((root / sub).glob("*.py")):
            h.update(p.name.encode())
            h.update(p.read_bytes())
    for v in (__version__, numpy.__version__, scipy.__version__, jax.__version__):
        h.update(v.encode())
    return h.hexdigest()[:16]


def memo_path() -> str | None:
    """The memo file in the enabled cache folder, or ``None`` when none is enabled."""
    from superstat._cache import values_folder

    folder = values_folder()
    return None if folder is None else os.path.join(folder, f"planner-{_digest()}.json")


def _key(args) -> str:
    return json.dumps([repr(a) for a in args])


def _read(path) -> dict:
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _valid(value) -> bool:
    """A stored entry is a non-empty list of finite numbers (JSON ints or floats, not bools)."""
    return (isinstance(value, list) and bool(value)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in value))


def lookup(args):
    """The stored list of floats for ``args`` (a tuple of numbers and strings), or ``None``.

    What is read is checked: a damaged entry (not a list of finite numbers: NaN,
    inf, a string, a scalar, an empty list) is ignored with a ``UserWarning``
    naming the file, so the value is recomputed and the entry replaced."""
    path = memo_path()
    if path is None:
        return None
    value = _read(path).get(_key(args))
    if value is None:
        return None
    if not _valid(value):
        warnings.warn(f"the planner's memo {path} holds a damaged entry for {_key(args)} "
                      f"({str(value)[:80]}): ignored, the value is recomputed", UserWarning,
                      stacklevel=2)
        return None
    return [float(v) for v in value]


def store(args, values) -> None:
    """Add ``values`` (floats) for ``args``; the file is replaced atomically, so a reader
    never sees half a file (two writers at once may lose one entry, never corrupt one)."""
    path = memo_path()
    if path is None:
        return
    data = _read(path)
    data[_key(args)] = [float(v) for v in values]
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".planner-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh)
        os.replace(tmp, path)
    except OSError:
        if os.path.exists(tmp):
            os.unlink(tmp)
