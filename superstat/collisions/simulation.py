"""``simulate``: run ensembles of a scene and collect the requested observables.

Time ``t`` counts collisions per particle (every particle collides at Poisson
rate 1). Velocities are returned scaled, ``c = v / v0(t)`` with
``v0(t)^2 = T(t)/T0`` and ``T = (1/N) sum_i m_i v_i^2`` the fluid temperature
(for a mixture: both species together, so ``mean(m c^2) = 1`` over all
particles; impurities are not counted), and ``T0`` the sample's initial
temperature. To rescale species a by its own temperature use
``c * sqrt(m_a / exp(log_temperature[..., a] - 2 log_v0))``.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile

import jax
import jax.numpy as jnp
import numpy as np

from superstat._validation import check_array, check_choice, check_int
from superstat.collisions.config import DEFAULT_FRACTION, CollisionConfig, make_config
from superstat.collisions.driver import advance
from superstat.collisions.kernels import n_species1
from superstat.collisions.observe import observe_member
from superstat.collisions.state import init

__all__ = ["GasRun", "simulate", "DEFAULT_FRACTION"]


@dataclasses.dataclass(frozen=True)
class GasRun:
    """Result of :func:`simulate`. Arrays are NumPy; ``None`` where not observed.

    times: (n_times,) the times reached (requested times rounded to the
        scheme's grid: ``dt = 2K/N`` per batch step, ``1/(N/2 + n_imp)`` per event).
    velocities, S: (n_ensembles, n_times, N) scaled velocities and conditional
        variances (units of ``v0(t)`` and ``v0(t)^2``).
    log_v0: (n_ensembles, n_times).
    log_temperature, temperature: (n_ensembles, n_times) for the pure gas,
        (n_ensembles, n_times, 2) per species for a mixture (species 1, 2) and
        for the impurity scene (fluid, impurities); in units of ``T0``.
        ``temperature`` may underflow to 0 in long runs; ``log_temperature``
        does not.
    species: (N,) int8 (1 or 2) for a mixture, else None.
    impurity_velocities, impurity_S: (n_ensembles, n_times, n_impurities).
    collision_counts: (n_ensembles, n_times, N + n_impurities) collisions per
        particle so far.
    ecf: (n_ensembles, n_times, n_k) ``mean_i cos(k c_i)`` at ``ecf_k``.
    histogram: (n_ensembles, n_times, n_bins) counts of c in ``hist_edges``.
    """

    times: np.ndarray
    log_v0: np.ndarray
    scene: object
    method: str
    fraction: float
    n_particles: int
    n_impurities: int
    dtype: str
    config: CollisionConfig
    velocities: np.ndarray | None = None
    S: np.ndarray | None = None
    log_temperature: np.ndarray | None = None
    species: np.ndarray | None = None
    impurity_velocities: np.ndarray | None = None
    impurity_S: np.ndarray | None = None
    collision_counts: np.ndarray | None = None
    ecf: np.ndarray | None = None
    ecf_k: np.ndarray | None = None
    histogram: np.ndarray | None = None
    hist_edges: np.ndarray | None = None

    @property
    def beta(self):
        """Beck's fluctuating inverse temperature ``1/S`` (units of ``1/v0^2``)."""
        return None if self.S is None else 1.0 / self.S

    @property
    def temperature(self):
        """``T/T0`` (may underflow to 0; see ``log_temperature``)."""
        return None if self.log_temperature is None else np.exp(self.log_temperature)


def _scene_axis(scene, n_ensembles):
    """0 if the scene's fields are 1-D arrays of length n_ensembles (a sweep), else None."""
    nd = {int(np.ndim(v)) for v in jax.tree_util.tree_leaves(scene)}
    if nd == {0}:
        return None
    if nd != {1}:
        raise ValueError("scene fields must be scalars, or 1-D arrays (a sweep) of one length")
    lengths = {int(np.shape(v)[0]) for v in jax.tree_util.tree_leaves(scene)}
    if lengths != {n_ensembles}:
        raise ValueError(
            f"a swept scene needs fields of length n_ensembles={n_ensembles}, got {lengths}"
        )
    return 0


def _member_keys(key, n_e):
    """Member keys: ``split(key, n_ensembles)``, or ``key`` if it holds one per member."""
    if not jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.wrap_key_data(jnp.asarray(key, jnp.uint32))
    if key.ndim == 0:
        return jax.random.split(key, n_e)
    if key.shape != (n_e,):
        raise ValueError(f"key must be one key or {n_e} member keys, got shape {key.shape}")
    return key


def _place(tree, sharding):
    return jax.tree_util.tree_map(lambda a: jax.device_put(a, sharding), tree)


def _resolve_sharding(sharding, n_ensembles):
    if sharding is None:
        return None
    if sharding == "auto":
        devs = jax.devices()
        if len(devs) < 2 or n_ensembles % len(devs):
            return None
        mesh = jax.sharding.Mesh(np.array(devs), ("ensemble",))
        return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("ensemble"))
    if isinstance(sharding, jax.sharding.Sharding):
        return sharding
    raise ValueError(f"sharding must be None, 'auto' or a jax.sharding.Sharding, got {sharding!r}")


def _fingerprint(cfg, scene, times_u, n_ensembles, key_data, names):
    leaves = [np.asarray(v).tolist() for v in jax.tree_util.tree_leaves(scene)]
    return repr(
        (cfg, type(scene).__name__, leaves, list(times_u), n_ensembles, key_data.tolist(), names)
    )


def _save(path, states, keys_data, done, obs, fp):
    leaves = jax.tree_util.tree_leaves(jax.device_get(states))
    arrays = {f"state_{i}": np.asarray(a) for i, a in enumerate(leaves)}
    for name, vals in obs.items():
        arrays[f"obs_{name}"] = np.stack(vals) if vals else np.zeros((0,))
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".npz")
    with os.fdopen(fd, "wb") as fh:
        np.savez(
            fh,
            done=np.int64(done),
            n_obs=np.int64(len(next(iter(obs.values()), []))),
            fingerprint=np.array(fp),
            keys=keys_data,
            **arrays,
        )
    os.replace(tmp, path)


def _load(path, states_like, fp):
    with np.load(path, allow_pickle=False) as z:
        if str(z["fingerprint"]) != fp:
            raise ValueError(
                f"checkpoint {path!r} was written by a different run (settings differ)"
            )
        treedef = jax.tree_util.tree_structure(states_like)
        n_leaves = treedef.num_leaves
        leaves = [jnp.asarray(z[f"state_{i}"]) for i in range(n_leaves)]
        n_obs = int(z["n_obs"])
        obs = {k[4:]: list(z[k]) if n_obs else [] for k in z.files if k.startswith("obs_")}
        return jax.tree_util.tree_unflatten(treedef, leaves), int(z["done"]), obs


def simulate(
    key,
    scene,
    *,
    n_particles: int,
    times,
    n_ensembles: int = 1,
    method: str = "batch",
    fraction: float | None = None,
    n_impurities: int = 0,
    dtype="float64",
    observe=("velocities", "S", "temperature"),
    init_state: str = "gaussian",
    ecf_k=None,
    hist_edges=None,
    progress: bool = False,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: float = 10.0,
    resume: bool = False,
    sharding="auto",
) -> GasRun:
    """Simulate ``n_ensembles`` independent gases of ``n_particles`` (seed Eq. (1)).

    Args:
      key: a JAX PRNG key; member e uses ``split(key, n_ensembles)[e]``, so its
        result is the same whether it runs alone or among others. An array
        of ``n_ensembles`` keys gives the member keys directly (so
        ``simulate(keys[e:e+1], ..., n_ensembles=1)`` reruns member e alone).
      scene: :class:`~superstat.scenes.PureGas`, ``Mixture`` or ``Impurity``;
        fields may be 1-D arrays of length ``n_ensembles`` (a parameter sweep).
      times: sorted non-negative times (t = collisions per particle) at which
        to observe.
      method: ``"batch"`` (fraction ``f`` of the particles per step; the seed's
        scheme) or ``"exact"`` (the continuous-time process, exactly).
      fraction: ``f`` in (0, 1] for the batch scheme; ``None`` means
        ``DEFAULT_FRACTION`` (0.02; at least one pair per step), whose bias is
        below the noise of a 2.6e5-particle run (benchmarks/collisions.md).
      n_impurities: test particles of an ``Impurity`` scene (>= 1 there).
      dtype: ``"float64"`` (needs JAX 64-bit mode) or ``"float32"``.
      observe: any of ``"velocities"``, ``"S"``, ``"temperature"``, ``"counts"``,
        ``"ecf"`` (needs ``ecf_k``), ``"histogram"`` (needs ``hist_edges``).
      init_state: ``"gaussian"`` (the only initial law for which S is exact).
      progress: show a tqdm bar over stops.
      checkpoint: a ``.npz`` path written every ``checkpoint_every`` units of t
        (rounded to a whole number, at least 1) and at the end; with
        ``resume=True`` a run restarts from it and gives bit-identical results
        to an uninterrupted run (the renormalisation points do not depend on
        where a run stops). The file also holds the snapshots taken so far.
      sharding: ``"auto"`` places the ensemble axis over ``jax.devices()``
        when it divides evenly; ``None`` or a ``jax.sharding.Sharding``.

    Example::

        >>> import jax
        >>> from superstat.scenes import PureGas
        >>> run = simulate(jax.random.key(0), PureGas(r=0.5), n_particles=1024,
        ...                times=[0.0, 2.0], dtype="float32")
        >>> run.velocities.shape
        (1, 2, 1024)
    """
    cfg = make_config(
        scene,
        n_particles=n_particles,
        method=method,
        fraction=fraction,
        n_impurities=n_impurities,
        dtype=dtype,
        observe=observe,
    )
    names = (observe,) if isinstance(observe, str) else tuple(observe)
    n_e = check_int("n_ensembles", n_ensembles, 1, 2**31 - 1)
    check_choice("init_state", init_state, ("gaussian",))
    t_arr = check_array("times", times, ndim=1)
    if np.any(t_arr < 0):
        raise ValueError("times must be non-negative")
    if np.any(np.diff(t_arr) < 0):
        raise ValueError("times must be sorted in increasing order")
    dtype_j = jnp.dtype(cfg.dtype)
    if "ecf" in names:
        if ecf_k is None:
            raise ValueError("ecf_k must be given when observing 'ecf'")
        ecf_k = check_array("ecf_k", ecf_k, ndim=1)
    if "histogram" in names:
        if hist_edges is None:
            raise ValueError("hist_edges must be given when observing 'histogram'")
        hist_edges = check_array("hist_edges", hist_edges, ndim=1, min_size=2)
        if np.any(np.diff(hist_edges) <= 0):
            raise ValueError("hist_edges must be strictly increasing")
    check_array("checkpoint_every", [checkpoint_every])
    if checkpoint_every <= 0:
        raise ValueError("checkpoint_every must be > 0")
    scene_axis = _scene_axis(scene, n_e)
    sharding = _resolve_sharding(sharding, n_e)

    per_t = cfg.units_per_t
    big = cfg.units_per_block
    units = [int(round(float(t) * per_t)) for t in t_arr]
    if units[-1] >= big * (2**31 - 1):
        raise ValueError("times too long for the int32 block counter")
    chunk = max(1, int(round(checkpoint_every))) * big if checkpoint is not None else None
    stops = set(units)
    if chunk:
        stops |= set(range(chunk, units[-1], chunk))
    stops = sorted(stops)
    obs_set = set(units)

    keys = _member_keys(key, n_e)
    scene_j = jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype_j), scene)
    if scene_axis is None:
        states = jax.vmap(lambda k: init(k, scene_j, cfg))(keys)
    else:
        states = jax.vmap(lambda k, sc: init(k, sc, cfg))(keys, scene_j)
    if sharding is not None:
        states = _place(states, sharding)
        keys = _place(keys, sharding)
        if scene_axis is not None:
            scene_j = _place(scene_j, sharding)
    ek = jnp.asarray(np.zeros((0,)) if ecf_k is None else ecf_k, dtype_j)
    he = jnp.asarray(np.zeros((2,)) if hist_edges is None else hist_edges, dtype_j)
    vobs = jax.jit(
        jax.vmap(lambda s, sc: observe_member(s, sc, cfg, names, ek, he), in_axes=(0, scene_axis))
    )

    key_data = np.asarray(jax.random.key_data(keys))
    fp = _fingerprint(cfg, scene, units, n_e, key_data, names)
    obs: dict[str, list] = {}
    done = 0
    if checkpoint is not None and resume and os.path.exists(checkpoint):
        states, done, obs = _load(checkpoint, states, fp)
        if sharding is not None:
            states = _place(states, sharding)

    todo = [u for u in stops if u > done] if done else stops
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(stops), initial=len(stops) - len(todo), desc="collisions", unit="stop")
    n_seen = len(next(iter(obs.values()), []))
    for u in todo:
        states = advance(
            states,
            keys,
            scene_j,
            np.int32(u // big),
            np.int32(u % big),
            cfg=cfg,
            scene_axis=scene_axis,
        )
        if u in obs_set:
            o = jax.device_get(vobs(states, scene_j))
            repeats = units.count(u) if n_seen < len(units) else 0
            for _ in range(repeats):
                for name, val in o.items():
                    obs.setdefault(name, []).append(np.asarray(val))
                n_seen += 1
        done = u
        if bar is not None:
            bar.update(1)
        if checkpoint is not None and (u % chunk == 0 or u == stops[-1]):
            _save(checkpoint, states, key_data, done, obs, fp)
    if bar is not None:
        bar.close()

    def stacked(name):
        if name not in obs:
            return None
        return np.moveaxis(np.stack(obs[name]), 0, 1)

    t_reached = np.array([u / per_t for u in units])
    species = None
    if cfg.kind == "mixture" and scene_axis is None:
        n1 = int(n_species1(jax.tree_util.tree_map(np.asarray, scene), n_particles))
        species = np.where(np.arange(n_particles) < n1, 1, 2).astype(np.int8)
    return GasRun(
        times=t_reached,
        log_v0=stacked("log_v0"),
        scene=scene,
        method=method,
        fraction=cfg.fraction,
        n_particles=cfg.n_particles,
        n_impurities=cfg.n_impurities,
        dtype=cfg.dtype,
        config=cfg,
        velocities=stacked("velocities"),
        S=stacked("S"),
        log_temperature=stacked("log_temperature"),
        species=species,
        impurity_velocities=stacked("impurity_velocities"),
        impurity_S=stacked("impurity_S"),
        collision_counts=stacked("collision_counts"),
        ecf=stacked("ecf"),
        ecf_k=None if ecf_k is None else np.asarray(ecf_k),
        histogram=stacked("histogram"),
        hist_edges=None if hist_edges is None else np.asarray(hist_edges),
    )
