"""Checkpoint files of :func:`superstat.collisions.simulate`: write, read, check.

A checkpoint is an uncompressed ``.npz`` (no pickled objects) holding the
batched member states (``state_0 ..``), the snapshots taken so far
(``obs_<name>``, leading axis: snapshots), the counter ``done`` (units of the
scheme reached), ``n_obs``, the member key data, the run's settings (JSON, one
entry per setting) and a SHA-256 checksum of every array.

Reading is strict. A file that cannot be read, is not a checkpoint, was
written by a run with other settings, fails its checksum, or whose contents
are inconsistent (shapes, dtypes, non-finite values, counters that disagree
with the times) raises one :class:`ValueError` that names the file and what is
wrong with it, before anything is resumed. Files of the first format (a
fingerprint string, no checksum) are still read, with the same content checks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import zipfile
import zlib
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Fingerprint", "fingerprint", "save", "load", "FORMAT"]

FORMAT = 2
_ADVICE = "delete it, or run with resume=False to start afresh"


class Fingerprint(NamedTuple):
    """The settings a checkpoint must match: per-setting strings and the legacy repr."""

    settings: dict
    legacy: str


def fingerprint(cfg, scene, times_u, n_ensembles, key_data, names) -> Fingerprint:
    leaves = [np.asarray(v).tolist() for v in jax.tree_util.tree_leaves(scene)]
    keys = np.asarray(key_data).tolist()
    settings = {
        "scene": repr((type(scene).__name__, leaves)),
        "n_ensembles": repr(int(n_ensembles)),
        "times": repr([int(u) for u in times_u]),
        "observe": repr(tuple(names)),
        "key": repr(keys),
    }
    for f in dataclasses.fields(cfg):  # each static setting on its own, so it can be named
        settings[f.name] = repr(getattr(cfg, f.name))
    legacy = repr(
        (cfg, type(scene).__name__, leaves, list(times_u), n_ensembles, keys, names)
    )
    return Fingerprint(settings, legacy)


def _checksum(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save(path, states, keys_data, done, obs, fp: Fingerprint) -> None:
    """Write atomically (a temporary file in the same folder, then ``os.replace``)."""
    leaves = jax.tree_util.tree_leaves(jax.device_get(states))
    arrays = {f"state_{i}": np.asarray(a) for i, a in enumerate(leaves)}
    for name, vals in obs.items():
        arrays[f"obs_{name}"] = np.stack(vals) if vals else np.zeros((0,))
    arrays["done"] = np.int64(done)
    arrays["n_obs"] = np.int64(len(next(iter(obs.values()), [])))
    arrays["keys"] = np.asarray(keys_data)
    arrays["format"] = np.int64(FORMAT)
    arrays["settings"] = np.array(json.dumps(fp.settings, sort_keys=True))
    arrays["checksum"] = np.array(_checksum(arrays))
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, fingerprint=np.array(fp.legacy), **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


class _Bad(Exception):
    """What is wrong with a checkpoint (turned into one ValueError naming the file)."""


def _short(text, n=60):
    text = str(text)
    return text if len(text) <= n else text[: n - 3] + "..."


def _read(path) -> dict:
    try:
        with open(path, "rb") as fh:  # our own handle: closed even when the zip is broken
            head = fh.read(6)
            fh.seek(0)
            if not head.startswith((b"PK", b"\x93NUMPY")) and not head.startswith(b"\x80"):
                raise _Bad("it is not a checkpoint: not an .npz file (a zip archive); "
                           f"it starts with {head!r}")
            z = np.load(fh, allow_pickle=False)
            if not hasattr(z, "files"):
                raise _Bad("it is a single .npy array, not an .npz checkpoint")
            with z:
                return {k: np.asarray(z[k]) for k in z.files}
    except _Bad:
        raise
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise _Bad("it holds pickled Python objects, which a checkpoint never does") from None
        raise _Bad(f"it cannot be read as .npz ({_short(exc, 120)})") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, KeyError, TypeError) as exc:
        kind = type(exc).__name__
        raise _Bad(f"it is truncated or corrupt ({kind}: {_short(exc, 120)})") from None


def _scalar_int(z, name) -> int:
    a = z[name]
    if a.shape != () or not np.issubdtype(a.dtype, np.integer):
        raise _Bad(f"'{name}' must be an integer scalar, got dtype {a.dtype} shape {a.shape}")
    return int(a)


def _compare_settings(z, fp: Fingerprint):
    if "settings" in z:
        try:
            saved = json.loads(str(z["settings"]))
        except (ValueError, TypeError):
            raise _Bad("its settings entry is not valid JSON") from None
        if not isinstance(saved, dict):
            raise _Bad("its settings entry is not a table of settings")
        # in order, the most telling first; the times in units of the scheme last, since
        # they follow from other settings (the exact scheme's units from n_particles)
        order = [n for n in fp.settings if n != "times"] + ["times"]
        for name in order:
            mine = fp.settings[name]
            theirs = saved.get(name)
            if theirs != mine:
                detail = (
                    "the member keys differ" if name == "key"
                    else f"{_short(theirs)} in the file, {_short(mine)} in this run"
                )
                unit = " (in units of the scheme)" if name == "times" else ""
                raise _Bad(
                    f"it was written by a different run: the setting '{name}'{unit} differs "
                    f"({detail})"
                )
    elif str(z["fingerprint"]) != fp.legacy:
        raise _Bad("it was written by a different run (settings differ)")


def _check_contents(z, states_like, obs_like, done, n_obs, *, units, stops, big):
    treedef = jax.tree_util.tree_structure(states_like)
    like = jax.tree_util.tree_leaves(states_like)
    fields = states_like._fields
    leaves = []
    for i, ref in enumerate(like):
        name = f"state_{i}"
        if name not in z:
            raise _Bad(f"it lacks the state array '{name}' ({fields[i]})")
        a = z[name]
        if a.shape != tuple(ref.shape) or a.dtype != ref.dtype:
            raise _Bad(
                f"state '{fields[i]}' has shape {a.shape} and dtype {a.dtype}, "
                f"expected {tuple(ref.shape)} and {ref.dtype}"
            )
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise _Bad(f"state '{fields[i]}' holds {int(np.sum(~np.isfinite(a)))} NaN or inf")
        leaves.append(a)
    st = dict(zip(fields, leaves, strict=False))
    if st["x"].shape[-1] == 2 and np.any(st["x"][..., 1] < 0):
        raise _Bad("state 'x' holds negative conditional variances S")
    for name in ("block", "within", "n_steps", "counts", "pending"):
        if name in st and np.any(st[name] < 0):
            raise _Bad(f"state counter '{name}' is negative")
    if done != 0 and done not in stops:
        raise _Bad(f"'done' = {done} is not one of this run's stops (units of the scheme)")
    reached = st["block"].astype(np.int64) * big + st["within"]
    if np.any(reached != done) or np.any(st["within"] >= big):
        raise _Bad(
            f"the state counters (block, within) give {np.unique(reached).tolist()[:4]} units "
            f"reached, but 'done' = {done}"
        )
    if np.any(st["n_steps"] > done):
        raise _Bad(f"state 'n_steps' exceeds the units reached ('done' = {done})")
    expect_obs = sum(1 for u in units if u <= done)
    if n_obs != expect_obs:
        raise _Bad(
            f"'n_obs' = {n_obs}, but {expect_obs} snapshots fall at or before 'done' = {done}"
        )
    obs = {}
    for name, ref in obs_like.items():
        key = f"obs_{name}"
        if key not in z:
            raise _Bad(f"it lacks the snapshots '{key}'")
        a = z[key]
        if n_obs == 0:
            obs[name] = []
            continue
        want = (n_obs,) + tuple(ref.shape)
        if a.shape != want or a.dtype != ref.dtype:
            raise _Bad(
                f"snapshots '{name}' have shape {a.shape} and dtype {a.dtype}, "
                f"expected {want} and {ref.dtype}"
            )
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise _Bad(f"snapshots '{name}' hold NaN or inf")
        obs[name] = list(a)
    extra = sorted(k for k in z if k.startswith("obs_") and k[4:] not in obs_like)
    if extra:
        raise _Bad(f"it holds snapshots this run does not observe: {extra}")
    states = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a) for a in leaves])
    return states, obs


def load(path, states_like, obs_like, fp: Fingerprint, *, units, stops, big):
    """``(states, done, obs)`` from ``path``, or one ValueError naming it and the fault.

    ``states_like``: the batched initial states (shapes and dtypes to match);
    ``obs_like``: name -> shape/dtype of one snapshot (``jax.eval_shape`` of the
    observer); ``units``: the observation times in units of the scheme;
    ``stops``: every unit at which the run stops (where a checkpoint can be
    written); ``big``: units per block.
    """
    try:
        z = _read(path)
        for name in ("done", "n_obs", "keys", "fingerprint"):
            if name not in z:
                raise _Bad(f"it lacks the entry '{name}', so it is not a superstat checkpoint")
        fmt = _scalar_int(z, "format") if "format" in z else 1
        if fmt > FORMAT:
            raise _Bad(f"it has format {fmt}, newer than this version reads ({FORMAT})")
        _compare_settings(z, fp)
        if fmt >= 2:
            if "checksum" not in z:
                raise _Bad("it lacks its checksum")
            arrays = {k: v for k, v in z.items() if k not in ("checksum", "fingerprint")}
            if str(z["checksum"]) != _checksum(arrays):
                raise _Bad(
                    "its arrays do not match their checksum: the file was edited or damaged "
                    "after it was written"
                )
        done = _scalar_int(z, "done")
        n_obs = _scalar_int(z, "n_obs")
        states, obs = _check_contents(
            z, states_like, obs_like, done, n_obs, units=units, stops=stops, big=big
        )
    except _Bad as bad:
        raise ValueError(
            f"checkpoint {os.fspath(path)!r} cannot be resumed: {bad}; {_ADVICE}"
        ) from None
    return states, done, obs
