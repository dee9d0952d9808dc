"""The GPU pressure solve (isph/cuda_pcg.py) under numba's CUDA simulator, against scipy's
direct solve and the CPU solvers.

The simulator must be chosen before numba.cuda is first imported, so the GPU side runs in a
fresh interpreter (NUMBA_ENABLE_CUDASIM=1), as tests/test_cuda_launchers.py does; the systems,
the reference solutions and the CPU solvers' iteration counts are computed here, in plain
numpy / Numba, and handed over in an .npz file. The simulator runs every CUDA thread in Python:
the systems are small (400 and 288 rows), and so is the hierarchy's coarsest size (MAX_COARSE,
for the CPU's hierarchy too, so that both cycles run on the very same levels; at the CPU's
max_coarse = 500 either system would be its own coarsest level, solved directly in one
iteration).

Accuracy bound: for SPD A, |x - x*| / |x*| <= kappa_2(A) |b - A x| / |b|, and a converged solve
has |b - A x| / |b| <= 10 tolerance (the CPU's acceptance, PressureSolver._converged), so the
relative error in the 2-norm must lie below 10 kappa_2(A) tolerance (and below kappa_2 times the
residual the solver reports).
"""
import json
import math
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from overwash.case import loads_case
from overwash.geometry import build_particles
from overwash.isph import ppe
from overwash.isph.free_surface import DIVERGENCE, surface_pass
from overwash.kernels import KERNEL_IDS, SUPPORT
from overwash.neighbours import CellGrid

TOL = 1e-6
MAX_COARSE = 20  # the coarsest size of both hierarchies (pyamg's max_coarse)
MAX_IT = 300

BOX = """
name = "small box"
[resolution]
dx = 0.05

[[geometry.fluid]]
polygon = [[0.0, 0.0], [1.2, 0.0], [1.2, 0.6], [0.0, 0.6], [0.0, 0.0]]

[[geometry.wall]]
polyline = [[0.0, 0.9], [0.0, 0.0], [1.2, 0.0], [1.2, 0.9]]
solid_side = "right"

[time]
end_time = 1.0
"""


def poisson_2d(m):
    """The 5-point Laplacian on an m x m grid of interior nodes, Dirichlet boundary (eliminated)."""
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m), dtype=np.float64)
    I = sp.eye(m, dtype=np.float64)
    return (sp.kron(I, T) + sp.kron(T, I)).tocsr()


def ppe_system(dt=1e-3):
    """The PPE of a 24 x 12 water box with walls (288 rows, float32 values, unsorted rows as the
    assembly leaves them) under a smooth divergent velocity field, as tests/test_ppe.py builds
    its box's."""
    case = loads_case(BOX)
    p = build_particles(case)
    h = case.h
    kid = KERNEL_IDS[case.resolution.kernel]
    g = np.array([0.0, -case.fluid.gravity])
    xmin, xmax, ymin, ymax = case.domain_bounds()
    pad = 4 * h
    nb = CellGrid((xmin - pad, xmax + pad, ymin - pad, ymax + pad), SUPPORT * h,
                  p.n).build(p.pos, SUPPORT * h)
    n, nf = p.n, p.n_fluid
    x, y = p.pos[:, 0], p.pos[:, 1]
    vel = np.column_stack([0.1 * np.sin(0.5 * math.pi * x) * np.cos(math.pi * y),
                           0.05 * y ** 2 - 0.03 * np.cos(math.pi * x)])
    vel[nf:] = 0.0
    o = dict(div_u=np.zeros(n), rho_star=np.full(n, p.rho0), div_r=np.zeros(n),
             normal=np.zeros((n, 2)), surface=np.zeros(n, np.int8), correction=np.zeros((n, 4)),
             dwr=np.empty(nb.n_pairs))
    surface_pass(p.pos, vel, nf, nb.offsets, nb.indices, h, kid, p.volume, p.rho0, dt,
                 DIVERGENCE, case.solver.free_surface_threshold, o["div_u"], o["rho_star"],
                 o["div_r"], o["normal"], o["surface"], o["correction"], o["dwr"], np.ones(n))
    system = ppe.assemble(p.pos, nf, nb, o["dwr"], o["surface"], o["rho_star"], p.rho0, p.mass,
                          h, kid, g, p.wall_acc, o["div_u"], dt)
    return system.matrix, system.rhs


SCRIPT = textwrap.dedent("""
    import json, sys, time
    sys.setswitchinterval(5e-4)  # the simulator's block manager polls its threads: hand over often
    import numpy as np
    import scipy.sparse as sp
    from overwash.isph import cuda_pcg as cp
    from overwash.isph.ppe import PressureSolver

    assert cp.SIMULATOR
    TOL, MAX_COARSE, MAX_IT = float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    d = np.load(sys.argv[1])
    out = {}
    for name in ("poisson", "ppe", "poisson2"):
        n = len(d[name + "_b"])
        A = sp.csr_matrix((d[name + "_data"], d[name + "_indices"], d[name + "_indptr"]),
                          shape=(n, n))
        b = d[name + "_b"]
        t = time.time()
        if name == "poisson2":  # the kept hierarchy of the first Poisson solve, a new matrix
            solver = out["poisson"]["solver"]
        else:
            solver = PressureSolver("amg", TOL, MAX_IT, device="cuda", max_coarse=MAX_COARSE)
        x, info = solver.solve(A, b, np.zeros(n))
        it, res = info.iterations, info.residual
        r = dict(solver=solver, x=x.tolist(), it=it, res=res,
                 levels=[lv.A.shape[0] for lv in solver._ml.levels],
                 setups=solver.setups, omega=[L.omega for L in solver._vcycle.levels],
                 seconds=time.time() - t)
        if name == "poisson":  # the device's own Jacobi-preconditioned CG, for comparison
            t = time.time()
            xj, itj, resj = cp.cuda_pcg(cp.DeviceCSR.from_scipy(A), cp.to_device(b), None,
                                        cp.CudaJacobi(A), TOL, MAX_IT)
            r.update(jacobi_it=itj, jacobi_res=resj, jacobi_x=xj.copy_to_host().tolist(),
                     jacobi_seconds=time.time() - t)
            # one iteration allowed: not converged (PressureSolver would go on to its host
            # fallbacks, which end in a direct solve)
            _, it1, res1 = cp.cuda_pcg(cp.DeviceCSR.from_scipy(A), cp.to_device(b), None,
                                       solver._vcycle, TOL, 1)
            r["one_iteration"] = [it1, res1]
            # b = 0: x = 0 without an iteration
            x0, info0 = PressureSolver("amg", TOL, MAX_IT, device="cuda",
                                       max_coarse=MAX_COARSE).solve(A, np.zeros(n), np.ones(n))
            r["zero_rhs"] = [float(np.abs(x0).max()), info0.iterations, info0.residual]
        out[name] = r
    for r in out.values():
        del r["solver"]
    print("RESULT=" + json.dumps(out))
""")


def _cpu_counts(A, b):
    """Iterations of PressureSolver("amg") on the MAX_COARSE hierarchy and of "jacobi_cg"."""
    amg = ppe.PressureSolver("amg", tolerance=TOL, max_iterations=MAX_IT, max_coarse=MAX_COARSE)
    x_amg, info = amg.solve(A, b, np.zeros_like(b))
    levels = [lv.A.shape[0] for lv in amg._ml.levels]
    jac = ppe.PressureSolver("jacobi_cg", tolerance=TOL, max_iterations=MAX_IT)
    _, info_j = jac.solve(A, b, np.zeros_like(b))
    return dict(amg_it=info.iterations, amg_levels=levels, jacobi_cg_it=info_j.iterations,
                amg_x=x_amg)


def test_cuda_pcg_under_the_simulator(tmp_path):
    old_threads = numba.get_num_threads()
    numba.set_num_threads(1)  # small systems on a loaded machine: threads cost more than they give
    try:
        rng = np.random.default_rng(3)
        A_p = poisson_2d(20)
        b_p = rng.normal(size=A_p.shape[0])
        # the same sparsity, another diagonal: solved with the first solve's kept hierarchy
        A_p2 = (A_p + sp.diags(0.2 * rng.random(A_p.shape[0]))).tocsr()
        b_p2 = rng.normal(size=A_p.shape[0])
        A_w, b_w = ppe_system()
        systems = {"poisson": (A_p, b_p), "ppe": (A_w, b_w), "poisson2": (A_p2, b_p2)}
        arrays, ref = {}, {}
        for name, (A, b) in systems.items():
            arrays.update({name + "_indptr": A.indptr, name + "_indices": A.indices,
                           name + "_data": A.data, name + "_b": b})
            A64 = A.astype(np.float64)
            ev = np.linalg.eigvalsh(A64.toarray())
            assert ev[0] > 0, f"{name}: not positive definite (smallest eigenvalue {ev[0]:.3e})"
            ref[name] = dict(x=spla.spsolve(A64.tocsc(), b), kappa=ev[-1] / ev[0])
            if name != "poisson2":
                ref[name].update(_cpu_counts(A, b))
    finally:
        numba.set_num_threads(old_threads)
    assert A_w.dtype == np.float32 and 200 <= A_w.shape[0] <= 400
    path = tmp_path / "systems.npz"
    np.savez(path, **arrays)

    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(path), repr(TOL), str(MAX_COARSE),
                        str(MAX_IT)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    gpu = json.loads(r.stdout.split("RESULT=")[-1])

    for name in ("poisson", "ppe", "poisson2"):
        g, c = gpu[name], ref[name]
        x = np.asarray(g["x"])
        err = np.linalg.norm(x - c["x"]) / np.linalg.norm(c["x"])
        bound = 10 * c["kappa"] * TOL
        print(f"{name}: {len(x)} rows, levels {g['levels']}, omega {np.round(g['omega'], 3)}, "
              f"GPU V-cycle PCG {g['it']} it (res {g['res']:.2e}, {g['seconds']:.1f} s in the "
              f"simulator), rel. error {err:.2e} <= {bound:.2e} (kappa {c['kappa']:.0f})")
        assert g["res"] <= TOL * 10
        assert err <= c["kappa"] * g["res"] * (1 + 1e-6) + 1e-12
        assert err <= bound
        if name == "poisson2":
            assert g["setups"] == 1, "the kept hierarchy was rebuilt"
            continue
        assert len(g["levels"]) >= 2, "a one-level hierarchy tests nothing of the cycle"
        assert g["levels"] == c["amg_levels"], "GPU and CPU set up different hierarchies"
        print(f"{name}: CPU PressureSolver('amg') {c['amg_it']} it, Jacobi-PCG (CPU, scipy) "
              f"{c['jacobi_cg_it']} it")
        # far fewer iterations than the diagonal preconditioner, and within a small factor of
        # the CPU's Gauss-Seidel cycle on the same levels (Jacobi smooths less)
        assert 3 * g["it"] <= c["jacobi_cg_it"]
        assert g["it"] <= 2 * c["amg_it"] + 2
    p = gpu["poisson"]
    print(f"poisson: Jacobi-PCG on the device {p['jacobi_it']} it ({p['jacobi_seconds']:.1f} s)")
    assert abs(p["jacobi_it"] - ref["poisson"]["jacobi_cg_it"]) <= 2  # the same method as scipy's
    assert p["jacobi_res"] <= TOL
    assert 3 * p["it"] <= p["jacobi_it"]
    assert p["one_iteration"][0] == 1 and p["one_iteration"][1] > TOL
    assert p["zero_rhs"] == [0.0, 0, 0.0]
