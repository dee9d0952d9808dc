"""The CUDA launchers against the CPU launchers, under numba's CUDA simulator.

The simulator runs each CUDA thread in Python, so this checks that a launcher gives every
particle the same body with the same bundles as the CPU (the indexing, the bounds guard, the
bundles), not the GPU's code generation, which needs a GPU. The simulator must be chosen before
numba.cuda is first imported, so the comparison runs in a fresh interpreter.
"""
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import numpy as np
    from overwash.neighbours import CellGrid
    from overwash.kernels import KERNEL_IDS
    from overwash.isph import predictor as cpu, free_surface as cpu_fs
    from overwash import cuda_launchers as gpu

    rng = np.random.default_rng(7)
    dx, n_side = 0.01, 14
    xs = (np.arange(n_side) + 0.5) * dx
    pos = np.array([(x, y) for y in xs for x in xs]) + rng.normal(0, 0.1 * dx, (n_side**2, 2))
    n, nf, h = len(pos), len(pos) - 20, 1.2 * dx  # the last 20 stand for wall particles
    nb = CellGrid((-dx, (n_side + 1) * dx, -dx, (n_side + 1) * dx), 2 * h, n).build(pos, 2 * h)
    vel = rng.normal(0, 0.1, (n, 2))
    surface = (rng.random(n) < 0.3).astype(np.int8)
    kid, vol, nu = KERNEL_IDS["sinc5"], dx * dx, 1e-3
    worst = 0.0
    out = {}
    for name, mod, fs in (("cpu", cpu, cpu_fs), ("gpu", gpu, gpu)):
        nu_eff, div_u = np.zeros(n), np.zeros(n)
        mod.effective_viscosity(pos, vel, surface, nf, nb.offsets, nb.indices, h, kid, vol, nu,
                                dx, 1.5, True, nu_eff, div_u)
        vs, ps = np.zeros((n, 2)), np.zeros((n, 2))
        mod.predict(pos, vel, nf, nb.offsets, nb.indices, h, kid, vol, nu, nu_eff, 0.0, -9.81,
                    1e-3, 0.5, vs, ps)
        sf = [np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 2)), surface.copy(),
              np.zeros((n, 4)), np.zeros(nb.n_pairs, dtype=np.float32), np.zeros(n)]
        fs.surface_pass(ps, vs, nf, nb.offsets, nb.indices, h, kid, vol, 1000.0, 1e-3, 0, 1.5,
                        *sf)
        out[name] = (nu_eff, div_u, vs, ps, *sf)
    for a, b in zip(out["cpu"], out["gpu"]):
        worst = max(worst, float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300)))
    assert (out["cpu"][0][:nf] > nu).any(), "no surface viscosity: the test would see nothing"
    assert np.all(out["gpu"][2][nf:] == 0.0), "the guard let threads past n_fluid"
    sf_cpu = out["cpu"][4:]
    assert 0 < int(sf_cpu[4][:nf].sum()) < nf, "no surface and no interior: a weak comparison"
    assert (sf_cpu[5][:nf, 0] == 1.0).any() and (sf_cpu[5][:nf, 0] != 1.0).any(), "corrections"
    print(f"worst={worst:.3e}")
""")


def test_cuda_launchers_match_the_cpu_under_the_simulator():
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    worst = float(r.stdout.strip().split("worst=")[-1])
    assert worst <= 1e-12, worst  # the same arithmetic in the same order: expected 0
