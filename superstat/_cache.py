"""An opt-in persistent compilation cache, so a second run does not compile again.

JAX can keep compiled executables on disk (``jax_compilation_cache_dir``);
a later process that builds the same computation (same shapes, dtypes,
options, JAX version and device) loads it instead of compiling. NUTS in
:func:`superstat.inference.fit` and the collision driver are the costly
compilations (seconds each on a CPU; benchmarks/inference.md measures the
difference). The folder is per user, never a fixed machine path:
``$SUPERSTAT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/superstat/jax``, else
``~/.cache/superstat/jax``. The same folder keeps the planner's
pseudo-true values (:mod:`superstat.planning._memo`), the other cost a second
run of the main job would pay again.

Example::

    >>> import superstat
    >>> path = superstat.enable_compilation_cache()   # doctest: +SKIP
"""

from __future__ import annotations

import os

import jax

__all__ = ["enable_compilation_cache", "default_cache_dir", "values_folder"]

_VALUES_FOLDER: list = [None]  # where the planner keeps its values (superstat.planning._memo)


def default_cache_dir() -> str:
    """The per-user cache folder (see the module docstring); not created here."""
    if os.environ.get("SUPERSTAT_CACHE_DIR"):
        return os.environ["SUPERSTAT_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "superstat", "jax")


def _writable_folder(path) -> str:
    """``path`` as a folder that exists (created if missing) and takes new files.

    Raises ValueError naming ``path``: not a string or path, empty, an existing
    file, a folder that cannot be created, or one where no file can be
    written (read-only, or a virtual file system such as ``/proc``).
    """
    import tempfile

    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a folder name (a str or os.PathLike), got {path!r}")
    folder = os.fspath(path)
    if not isinstance(folder, str) or not folder.strip():
        raise ValueError(f"path must be a non-empty folder name, got {path!r}")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ValueError(f"path must be a folder, got the existing file {folder!r}")
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".superstat-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(
            f"path must be a folder where files can be written, got {folder!r} ({exc})"
        ) from None
    return folder


def enable_compilation_cache(path=None, *, min_compile_seconds: float = 0.0) -> str:
    """Turn JAX's persistent compilation cache on; returns the folder used.

    ``path``: the folder (default :func:`default_cache_dir`, created if
    missing; it must take new files). Computations that took less than
    ``min_compile_seconds`` (a finite number >= 0) to compile are not stored;
    the default 0 stores every one, because a run
    of the main job is many compilations of well under a second each (the
    per-ensemble fits compile nothing), and it is their sum that a second
    run saves. The planner's pseudo-true values are kept in the same folder
    (:mod:`superstat.planning._memo`). Call it once, before the first
    compilation. Bad arguments raise ValueError naming them, before anything
    is turned on.
    """
    from superstat._validation import check_range

    seconds = check_range("min_compile_seconds", min_compile_seconds, 0.0, None)
    folder = _writable_folder(path if path is not None else default_cache_dir())
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(seconds))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _VALUES_FOLDER[0] = folder
    return folder


def values_folder() -> str | None:
    """The folder :func:`enable_compilation_cache` turned on in this process, or ``None``."""
    return _VALUES_FOLDER[0]
