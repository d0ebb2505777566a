"""Checkpoints of simulate(): every kind of damage is one clear ValueError.

One test per kind of damage (unreadable, truncated, corrupt, foreign, pickled,
missing entries, edited contents with or without a recomputed checksum,
settings from another run), the warning of ``resume=True`` without a file, a
first-format file that still resumes, a run killed with SIGKILL in a
subprocess that resumes bit for bit, and the reproducibility guarantee of the
``simulate`` docstring, tested exactly as stated.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import jax
import numpy as np
import pytest

from superstat.collisions import _checkpoint, simulate
from superstat.scenes import Mixture, PureGas

# The module fixture's uninterrupted run is shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("checkpoint_damage")

KEY = jax.random.key(0)
GAS = PureGas(r=0.5)
KW = dict(n_particles=128, times=[1.0, 3.0], n_ensembles=2, checkpoint_every=1.0,
          method="batch", backend="jax")  # the JAX route's checkpoints (numba's: test_*numba*)


@pytest.fixture(scope="module")
def full():
    return simulate(KEY, GAS, **KW)


@pytest.fixture
def ckpt(tmp_path):
    """A valid checkpoint of a run interrupted after t = 2 (written by the t <= 2 run)."""
    path = os.fspath(tmp_path / "run.npz")
    calls = {"n": 0}
    import superstat.collisions.simulation as sim

    real = sim._save

    def save_then_stop(*a, **k):
        real(*a, **k)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    sim._save = save_then_stop
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate(KEY, GAS, **KW, checkpoint=path)
    finally:
        sim._save = real
    return path


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: np.asarray(z[k]) for k in z.files}


def _rewrite(path, arrays, *, checksum=True):
    arrays = dict(arrays)
    if checksum:
        body = {k: v for k, v in arrays.items() if k not in ("checksum", "fingerprint")}
        arrays["checksum"] = np.array(_checkpoint._checksum(body))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _resume_fails(path, *patterns, **kw):
    with pytest.raises(ValueError) as info:
        simulate(KEY, GAS, **{**KW, **kw}, checkpoint=path, resume=True)
    msg = str(info.value)
    assert repr(path) in msg or path in msg, msg  # names the file
    for p in patterns:
        assert p in msg, msg
    return msg


def test_valid_checkpoint_resumes_bit_identically(ckpt, full):
    resumed = simulate(KEY, GAS, **KW, checkpoint=ckpt, resume=True)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.S, full.S)


# --- files that cannot be read -------------------------------------------------------
def test_empty_file(ckpt):
    open(ckpt, "wb").close()
    _resume_fails(ckpt, "cannot be resumed")


def test_random_bytes(ckpt):
    with open(ckpt, "wb") as fh:
        fh.write(np.random.default_rng(0).bytes(4096))
    _resume_fails(ckpt, "cannot be resumed")


def test_truncated_file(ckpt):
    with open(ckpt, "rb") as fh:
        data = fh.read()
    with open(ckpt, "wb") as fh:
        fh.write(data[: len(data) // 2])
    _resume_fails(ckpt, "truncated or corrupt")


def test_corrupt_bytes_inside(ckpt):
    with open(ckpt, "rb") as fh:
        data = bytearray(fh.read())
    mid = len(data) // 3
    data[mid : mid + 64] = bytes(64)  # zero a stretch inside an array's data
    with open(ckpt, "wb") as fh:
        fh.write(bytes(data))
    _resume_fails(ckpt, "cannot be resumed")


def test_npy_file_renamed(ckpt):
    with open(ckpt, "wb") as fh:
        np.save(fh, np.zeros(10))
    _resume_fails(ckpt, "not an .npz")


def test_pickled_objects(ckpt):
    with open(ckpt, "wb") as fh:
        np.savez(fh, done=np.array([{"a": 1}], dtype=object))
    _resume_fails(ckpt, "pickled")


# --- foreign or incomplete files ------------------------------------------------------
def test_foreign_npz(ckpt):
    with open(ckpt, "wb") as fh:
        np.savez(fh, weights=np.ones(3))
    _resume_fails(ckpt, "not a superstat checkpoint")


def test_missing_entry(ckpt):
    arrays = _arrays(ckpt)
    del arrays["state_0"]
    _rewrite(ckpt, arrays)
    _resume_fails(ckpt, "state_0")


def test_missing_checksum(ckpt):
    arrays = _arrays(ckpt)
    del arrays["checksum"]
    _rewrite(ckpt, arrays, checksum=False)
    _resume_fails(ckpt, "checksum")


# --- edited contents, fingerprint kept -------------------------------------------------
@pytest.mark.parametrize("edit", ["nan", "rescale", "done"])
def test_edited_contents_fail_the_checksum(ckpt, edit):
    arrays = _arrays(ckpt)
    if edit == "nan":
        arrays["state_0"] = arrays["state_0"].copy()
        arrays["state_0"][0, 0, 0] = np.nan
    elif edit == "rescale":
        arrays["state_0"] = arrays["state_0"] * (1 + 1e-7)
    else:
        arrays["done"] = np.int64(-5)
    _rewrite(ckpt, arrays, checksum=False)
    _resume_fails(ckpt, "checksum")


@pytest.mark.parametrize(
    "edit, words",
    [
        ("nan", "NaN or inf"),
        ("negative_S", "negative conditional variances"),
        ("done", "'done' = -5"),
        ("done_off_grid", "not one of this run's stops"),
        ("counters", "state counters"),
        ("n_obs", "'n_obs'"),
        ("shape", "shape"),
        ("dtype", "dtype"),
        ("obs_nan", "snapshots"),
    ],
)
def test_edited_contents_with_a_recomputed_checksum(ckpt, edit, words):
    """Even with a valid checksum, inconsistent contents are refused, naming the fault."""
    a = _arrays(ckpt)
    x = a["state_0"].copy()
    if edit == "nan":
        x[0, 3, 0] = np.nan
        a["state_0"] = x
    elif edit == "negative_S":
        x[0, 3, 1] = -1.0
        a["state_0"] = x
    elif edit == "done":
        a["done"] = np.int64(-5)
    elif edit == "done_off_grid":
        a["done"] = a["done"] + 1
    elif edit == "counters":
        a["state_3"] = a["state_3"] + 1  # 'within' no longer matches 'done'
    elif edit == "n_obs":
        a["n_obs"] = a["n_obs"] + 1
    elif edit == "shape":
        a["state_0"] = x[:, :-1]
    elif edit == "dtype":
        a["state_0"] = x.astype(np.float32)
    else:
        v = a["obs_velocities"].copy()
        v[0, 0, 0] = np.inf
        a["obs_velocities"] = v
    _rewrite(ckpt, a)
    msg = _resume_fails(ckpt)
    assert words in msg, msg


# --- settings of another run -------------------------------------------------------------
@pytest.mark.parametrize(
    "change, setting",
    [
        (dict(n_ensembles=3), "n_ensembles"),
        (dict(times=[1.0, 4.0]), "times"),
        (dict(n_particles=256), "n_particles"),
        (dict(method="exact"), "method"),
        (dict(observe=("velocities",)), "observe"),
    ],
)
def test_other_settings_name_the_setting(ckpt, change, setting):
    msg = _resume_fails(ckpt, "different run", **change)
    assert f"'{setting}'" in msg, msg


def test_other_scene_and_key_are_named(ckpt):
    with pytest.raises(ValueError, match="'scene' differs"):
        simulate(KEY, PureGas(r=0.25), **KW, checkpoint=ckpt, resume=True)
    with pytest.raises(ValueError, match="'key' differs"):
        simulate(jax.random.key(1), GAS, **KW, checkpoint=ckpt, resume=True)


# --- no file, old format -----------------------------------------------------------------
def test_resume_without_a_file_warns_and_starts_fresh(tmp_path, full):
    path = os.fspath(tmp_path / "none.npz")
    with pytest.warns(UserWarning, match="does not exist: starting from t = 0"):
        run = simulate(KEY, GAS, **KW, checkpoint=path, resume=True)
    np.testing.assert_array_equal(run.velocities, full.velocities)


def test_first_format_file_still_resumes(ckpt, full):
    """A file of the first format (fingerprint only, no checksum) resumes as before."""
    a = _arrays(ckpt)
    for k in ("settings", "checksum", "format"):
        del a[k]
    _rewrite(ckpt, a, checksum=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resumed = simulate(KEY, GAS, **KW, checkpoint=ckpt, resume=True)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)


# --- a real kill -------------------------------------------------------------------------
@pytest.mark.slow
def test_sigkill_then_resume_is_bit_identical(tmp_path, full):
    """SIGKILL a checkpointing run in a subprocess; resuming gives the uninterrupted result.

    The subprocess sleeps 0.3 s after each save (so the kill falls mid-run, between or
    during writes; writes are atomic) and is killed once its checkpoint exists.
    """
    path = os.fspath(tmp_path / "killed.npz")
    code = textwrap.dedent(
        f"""
        import time, jax
        jax.config.update("jax_enable_x64", True)
        import superstat.collisions.simulation as sim
        from superstat.collisions import simulate
        from superstat.scenes import PureGas
        real = sim._save
        def slow_save(*a, **k):
            real(*a, **k)
            time.sleep(0.3)
        sim._save = slow_save
        simulate(jax.random.key(0), PureGas(r=0.5), checkpoint={path!r}, **{KW!r})
        print("FINISHED")
        """
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not os.path.exists(path) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        assert os.path.exists(path), proc.communicate()[1][-2000:]
        time.sleep(0.1)
        proc.send_signal(signal.SIGKILL)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == -signal.SIGKILL and "FINISHED" not in out
    resumed = simulate(KEY, GAS, **KW, checkpoint=path, resume=True)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.S, full.S)
    np.testing.assert_array_equal(resumed.log_v0, full.log_v0)


# --- reproducibility, as the simulate docstring states it -----------------------------------
MIX = Mixture(m1=2.0, m2=1.0, p=0.5, r11=0.9, r22=0.8, r12=0.7)


@pytest.mark.parametrize(
    "scene, dtype",
    [
        pytest.param(GAS, "float64", id="pure-float64", marks=pytest.mark.slow),
        pytest.param(MIX, "float32", id="mixture-float32", marks=pytest.mark.slow),
        pytest.param(GAS, "float32", id="pure-float32", marks=pytest.mark.slow),
        pytest.param(MIX, "float64", id="mixture-float64", marks=pytest.mark.slow),
    ],
)
def test_member_alone_equals_member_in_a_batch_to_rounding(scene, dtype):
    """Member e alone vs among 4: identical collision counts (the same random stream),
    floating-point outputs within 64 eps max(|x|, 1) elementwise at t <= 20.

    N = 300, E = 4 is a shape where XLA contracts the S update differently for E = 1
    and E = 4 (the last bit of some S differs), so the bound, not equality, is tested.
    (Slow: four compilations; the default suite tests the same promise at a smaller
    size in tests/collisions/test_collisions_api.py.)
    """
    kw = dict(n_particles=300, times=[0.0, 2.0, 20.0], dtype=dtype, method="batch",
              backend="jax", observe=("velocities", "S", "temperature", "counts"))
    keys = jax.random.split(jax.random.key(3), 4)
    many = simulate(keys, scene, n_ensembles=4, **kw)
    alone = simulate(keys[1:2], scene, n_ensembles=1, **kw)
    np.testing.assert_array_equal(many.collision_counts[1], alone.collision_counts[0])
    eps = np.finfo(dtype).eps
    for name in ("velocities", "S", "log_v0", "log_temperature"):
        a = np.asarray(getattr(many, name)[1], np.float64)
        b = np.asarray(getattr(alone, name)[0], np.float64)
        bound = 64 * eps * np.maximum(np.abs(b), 1.0)
        assert np.all(np.abs(a - b) <= bound), (name, np.max(np.abs(a - b) / bound))


def test_same_call_is_bit_identical_with_and_without_progress():
    kw = dict(n_particles=128, times=[0.0, 2.0], n_ensembles=2, method="batch", backend="jax",
              observe=("velocities", "S", "temperature"))
    a = simulate(jax.random.key(3), MIX, **kw)
    b = simulate(jax.random.key(3), MIX, **kw, progress=True)
    for name in ("velocities", "S", "log_v0", "log_temperature"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
