"""An opt-in persistent compilation cache, so a second run does not compile again.

JAX can keep compiled executables on disk (``jax_compilation_cache_dir``);
a later process that builds the same computation (same shapes, dtypes,
options, JAX version and device) loads it instead of compiling. NUTS in
:func:`superstat.inference.fit` and the collision driver are the costly
compilations (seconds each on a CPU; benchmarks/inference.md measures the
difference). The folder is per user, never a fixed machine path:
``$SUPERSTAT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/superstat/jax``, else
``~/.cache/superstat/jax``.

Example::

    >>> import superstat
    >>> path = superstat.enable_compilation_cache()   # doctest: +SKIP
"""

from __future__ import annotations

import os

import jax

__all__ = ["enable_compilation_cache", "default_cache_dir"]


def default_cache_dir() -> str:
    """The per-user cache folder (see the module docstring); not created here."""
    if os.environ.get("SUPERSTAT_CACHE_DIR"):
        return os.environ["SUPERSTAT_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "superstat", "jax")


def enable_compilation_cache(path=None, *, min_compile_seconds: float = 0.5) -> str:
    """Turn JAX's persistent compilation cache on; returns the folder used.

    ``path``: the folder (default :func:`default_cache_dir`, created if
    missing). Computations that took less than ``min_compile_seconds`` to
    compile are not stored. Call it once, before the first compilation.
    """
    folder = os.fspath(path) if path is not None else default_cache_dir()
    os.makedirs(folder, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_seconds))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return folder
