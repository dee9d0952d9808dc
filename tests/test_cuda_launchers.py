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
    from overwash.isph import predictor as cpu, free_surface as cpu_fs, corrector as cpu_co
    from overwash.isph import shifting as cpu_sh, surface_projection as cpu_sp, ppe as cpu_ppe
    from overwash.bodies import plate_coupling as cpu_pc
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
    pressure = 1000.0 * 9.81 * (0.2 - pos[:, 1]) + rng.normal(0, 5.0, n)
    wall_acc = rng.normal(0, 0.1, (n, 2))
    wall_normal = np.tile([0.0, 1.0], (n, 1))
    wall_depth = np.where(np.arange(n) % 2 == 0, 0.3 * dx, -1.0)
    for name, mod, fs, co in (("cpu", cpu, cpu_fs, cpu_co), ("gpu", gpu, gpu, gpu)):
        nu_eff, div_u = np.zeros(n), np.zeros(n)
        mod.effective_viscosity(pos, vel, surface, nf, nb.offsets, nb.indices, h, kid, vol, nu,
                                dx, 1.5, True, nu_eff, div_u,
                                eddy_coefficient=(0.12 * dx) ** 2)  # Smagorinsky on
        vs, ps = vel.copy(), pos.copy()  # as the step: walls keep theirs
        mod.predict(pos, vel, nf, nb.offsets, nb.indices, h, kid, vol, nu, nu_eff, 0.0, -9.81,
                    1e-3, 0.5, vs, ps)
        sf = [np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 2)), surface.copy(),
              np.zeros((n, 4)), np.zeros(nb.n_pairs, dtype=np.float32), np.zeros(n)]
        fs.surface_pass(ps, vs, nf, nb.offsets, nb.indices, h, kid, vol, 1000.0, 1e-3, 0, 1.5,
                        *sf, True)  # with the umbrella scan
        corr, rho_star, dwr = sf[5], sf[1], sf[6]
        acc = np.zeros((n, 2))
        co.pressure_acceleration(ps, pressure, nf, nb.offsets, nb.indices, dwr, h, kid, vol * 1000,
                                 rho_star, 1000.0, 0.0, -9.81, wall_acc, 2, corr, acc)
        rows = np.arange(0, nf, 3)
        co.add_pressure_acceleration(rows, ps, pressure, nf, nb.offsets, nb.indices, dwr,
                                     vol * 1000, rho_star, 1000.0, 0.0, 0.0, wall_acc, 2, corr,
                                     acc)
        co.hydrostatic_acceleration(ps, nf, nb.offsets, nb.indices, h, kid, vol, 0.0, -9.81, corr,
                                    acc)
        p2, v2 = pos.copy(), vel.copy()
        co.correct(p2, v2, vs, acc, nf, 1e-3)
        p2[:nf] += rng.normal(0, 0.3 * dx, (nf, 2)) if name == "cpu" else 0.0
        out[name] = (nu_eff, div_u, vs, ps, *sf, acc, p2, v2)
    # wall_contact on the same (jittered) positions for both
    p3 = out["cpu"][-2].copy()
    for name, co in (("cpu", cpu_co), ("gpu", gpu)):
        pw, vw = p3.copy(), out["cpu"][-1].copy()
        co.wall_contact(pw, vw, nf, nb.offsets, nb.indices, dx, wall_normal, wall_depth)
        out[name] = out[name][:-2] + (pw, vw)
    for name, sh in (("cpu", cpu_sh), ("gpu", gpu)):
        _, _, vs, ps, div_u, rho_star, div_r, normal, surf, corr = out["cpu"][:10]
        res = []
        for law, taylor in ((0, True), (1, False)):
            so, dv = np.zeros((n, 2)), np.zeros((n, 2))
            sh.shift(ps, vs, nf, nb.offsets, nb.indices, h, kid, vol, dx, law, 0.5, 1e-3, div_r,
                     surf, normal, corr, taylor, so, dv, 0.3 * h * h)
            res += [so, dv]
        out[name] = out[name] + tuple(res)
    for name, div, mark in (("cpu", cpu_sp._band_divergence, cpu_sp._mark_ring),
                            ("gpu", gpu.band_divergence, gpu.mark_ring)):
        _, _, vs, ps, div_u, rho_star, div_r, normal, surf, corr, dwr, kd, acc = out["cpu"][:13]
        rows = np.arange(1, nf, 2)
        d = np.zeros(len(rows))
        div(rows, ps, vs, acc, wall_acc, 0.0, -9.81, 1e-3, nf, nb.offsets, nb.indices, dwr, vol, d)
        level = np.full(nf, -1, dtype=np.int8)
        level[surf[:nf] == 1] = 0
        mark(np.nonzero(level == 0)[0], level, 1, nf, nb.offsets, nb.indices, dwr)
        out[name] = out[name] + (d, level.astype(float))
    # the PPE rows: counts, then the rows in the layout they give (the same for both)
    _, _, vs, ps, div_u, rho_star, div_r, normal, surf, corr, dwr, kd = out["cpu"][:12]
    wall_acc0 = np.zeros((n, 2))
    for name, rc, fr in (("cpu", cpu_ppe._row_counts, cpu_ppe._fill_rows),
                         ("gpu", gpu.row_counts, gpu.fill_rows)):
        counts, low, cross, reach = (np.zeros(nf, dtype=np.int64) for _ in range(4))
        rc(ps, nf, nb.offsets, nb.indices, dwr, surf, 32, counts, low, cross, reach)
        indptr = np.concatenate([[0], np.cumsum(counts)])
        nnz = int(indptr[-1])
        cols, dcols = np.zeros(nnz, dtype=np.int32), np.zeros(nnz, dtype=np.int32)
        vals, rhs = np.zeros(nnz, dtype=np.float32), np.zeros(nf)
        inv_diag, anchored = np.zeros(nf, dtype=np.float32), np.zeros(nf, dtype=np.bool_)
        dirichlet = 50.0 * surf[:nf].astype(float)
        fr(ps, nf, nb.offsets, nb.indices, dwr, surf, rho_star, 1000.0, vol * 1000, h, kid, 0.0,
           -9.81, wall_acc0, div_u, 1e-3, kd, div_r, 0.1, 1.5, 0.2, dirichlet, np.zeros(nf),
           indptr, cols, dcols, vals, rhs, 32, low, cross, inv_diag, anchored,
           correction=corr, laplacian_form=1)  # the corrected Laplacian reads the most
        out[name] = out[name] + (counts.astype(float), indptr.astype(float), cols.astype(float),
                                 vals.astype(float), rhs, inv_diag.astype(float),
                                 anchored.astype(float), low.astype(float))
    assert (out["cpu"][21] > 1).any() and (out["cpu"][21] == 1).any(), "rows of one kind only"
    # the plate passes: the last 20 particles stand for a plate here
    phi = rng.normal(0, 1.0, (20, 3, 2))
    for name, pc in (("cpu", cpu_pc), ("gpu", gpu)):
        f = np.zeros((20, 2))
        pc.plate_pair_forces(ps, vs, pressure, nf, nf, n, nb.offsets, nb.indices, h, kid, vol,
                             1000.0, 0.0, -9.81, wall_acc, 1e-3, out["cpu"][0], 0.9, f)
        sens = np.zeros((nf, 3))
        pc.rhs_sensitivity(ps, nf, nf, n, nb.offsets, nb.indices, dwr, surf, rho_star, 1000.0,
                           vol * 1000, h, phi, sens, corr, 1)
        out[name] = out[name] + (f, sens)
    assert (np.abs(out["cpu"][29]) > 0).any() and (np.abs(out["cpu"][30]) > 0).any(), "no force"
    assert len(out["cpu"]) == len(out["gpu"]) == 31
    for a, b in zip(out["cpu"], out["gpu"]):
        worst = max(worst, float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300)))
    assert (out["cpu"][0][:nf] > nu).any(), "no surface viscosity: the test would see nothing"
    assert np.all(out["gpu"][2][nf:] == vel[nf:]), "the guard let threads past n_fluid"
    sf_cpu = out["cpu"][4:]
    assert 0 < int(sf_cpu[4][:nf].sum()) < nf, "no surface and no interior: a weak comparison"
    assert (sf_cpu[5][:nf, 0] == 1.0).any() and (sf_cpu[5][:nf, 0] != 1.0).any(), "corrections"
    moved = np.abs(out["cpu"][13] - p3).max(axis=1) > 0
    assert moved[:nf].any(), "wall contact moved no particle: a weak comparison"
    assert (np.abs(out["cpu"][15]) > 0).any() and (np.abs(out["cpu"][16]) > 0).any(), "no shift"
    assert (out["cpu"][20] == 1).any() and (out["cpu"][20] == -1).any(), "no ring marked"
    print(f"worst={worst:.3e}")
""")


def test_cuda_launchers_match_the_cpu_under_the_simulator():
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    worst = float(r.stdout.strip().split("worst=")[-1])
    assert worst <= 1e-12, worst  # the same arithmetic in the same order: expected 0
