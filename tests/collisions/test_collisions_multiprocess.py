"""``simulate`` across two local CPU processes (``jax.distributed``) equals a one-process run."""

import json
import os
import socket
import subprocess
import sys

import jax
import numpy as np
import pytest

from superstat.collisions import numba_exact, simulate
from superstat.collisions.multiprocess import share
from superstat.scenes import PureGas

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

WORKER = """
import sys
import jax
jax.config.update("jax_enable_x64", True)
jax.distributed.initialize(coordinator_address=sys.argv[1], num_processes=2,
                           process_id=int(sys.argv[2]))
import json
import numpy as np
from superstat.collisions import simulate
from superstat.scenes import PureGas
kw = json.loads(sys.argv[4])
run = simulate(jax.random.key(5), PureGas(r=0.5), **kw)
if jax.process_index() == 0:
    np.savez(sys.argv[3], velocities=run.velocities, S=run.S,
             counts=run.collision_counts, log_v0=run.log_v0)
"""


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_share_covers_every_member_once():
    for e in (1, 2, 3, 7, 8):
        for p in (1, 2, 3):
            got = [i for q in range(p) for i in range(*share(e, p, q)[:2])]
            assert got == list(range(e))


def _run_two_processes(tmp_path, kw):
    addr = f"127.0.0.1:{_free_port()}"
    out = tmp_path / "run.npz"
    env = dict(os.environ, PYTHONPATH=ROOT, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    args = [json.dumps(kw)]
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, addr, str(i), str(out), *args],
                              cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for i in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
    return np.load(out)


@pytest.mark.slow  # two fresh JAX processes: about a minute on the 2-core machine
@pytest.mark.parametrize("backend", ["jax", "numba"])
def test_two_processes_equal_one_process(tmp_path, backend):
    """3 members over 2 processes (2 + 1): counts identical, floats to rounding
    (64 eps elementwise, as simulate documents for other batch shapes); with the
    numba backend bit for bit."""
    if backend == "numba":  # a declared dependency: missing numba fails, never skips
        assert numba_exact.available()
    kw = dict(n_particles=128, times=[0.5, 2.0], n_ensembles=3, method="exact",
              backend=backend, observe=["velocities", "S", "counts"])
    got = _run_two_processes(tmp_path, kw)
    ref = simulate(jax.random.key(5), PureGas(r=0.5), **kw)
    np.testing.assert_array_equal(got["counts"], ref.collision_counts)
    tol = 64 * np.finfo(np.float64).eps
    for name, r in (("velocities", ref.velocities), ("S", ref.S), ("log_v0", ref.log_v0)):
        g = got[name]
        assert g.shape == r.shape
        if backend == "numba":
            np.testing.assert_array_equal(g, r)
        else:
            assert np.all(np.abs(g - r) <= tol * np.maximum(np.abs(r), 1.0)), name
