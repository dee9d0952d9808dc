"""The CUDA neighbour search (overwash.cuda_neighbours) against the CPU's, under numba's simulator.

The simulator runs each CUDA thread in Python, so this checks the kernels' logic (the counting
sort with atomics, the block-wise prefix scan across blocks, the order within cells, the bodies
shared with the CPU and their bundles), not the GPU's code generation. The simulator must be
chosen before numba.cuda is first imported, so each check runs in a fresh interpreter.
"""
import os
import subprocess
import sys
import textwrap

NEIGHBOURS = textwrap.dedent("""
    import numpy as np
    from numba import cuda
    from overwash.neighbours import CellGrid, brute_force_neighbours
    from overwash.cuda_neighbours import THREADS, CudaCellGrid

    rng = np.random.default_rng(3)
    dx, m = 0.01, 17
    h = 1.2 * dx
    xs = (np.arange(m) + 0.5) * dx
    pos = np.array([(x, y) for y in xs for x in xs]) + rng.normal(0, 0.15 * dx, (m * m, 2))
    # outside the grid's bounds (clamped into edge cells): a close pair far to the left, one
    # far above and one below on the right
    pos[:4] = [[-1.0, 0.05], [-1.0 + 0.8 * h, 0.05 + 0.5 * h], [0.08, 5.0], [0.3, -0.4]]
    pos = np.ascontiguousarray(rng.permutation(pos))
    n = len(pos)
    far = [int(np.nonzero(pos[:, 0] == -1.0)[0][0]), int(np.nonzero(pos[:, 0] < -0.5)[0].max())]
    pad = 4 * h
    bounds = (-pad, m * dx + pad, -pad, m * dx + 0.3 + pad)  # empty rows above, as the step's
    cell = 2.5 * h
    cpu, gpu = CellGrid(bounds, cell, n), CudaCellGrid(bounds, cell, n)
    # several blocks of particles, and of cells: both prefix scans span blocks
    assert n > 2 * THREADS and gpu.ncx * gpu.ncy > THREADS, (n, gpu.ncx * gpu.ncy)
    skin = rng.uniform(0.0, 0.25 * h, n)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    ref_skin = d < np.minimum(2.3 * h, 2 * h + skin[:, None] + skin[None, :])
    assert ref_skin.sum() < (d < 2.3 * h).sum(), "the skins leave no pair out: a weak check"
    plain = brute_force_neighbours(pos, 2.5 * h)
    cases = [("plain", (pos, 2.5 * h), np.array([[j in s for j in range(n)] for s in plain])),
             ("skin", (pos, 2.3 * h, 2 * h, skin), ref_skin),
             ("skin, device inputs", (cuda.to_device(pos), 2.3 * h, 2 * h, cuda.to_device(skin)),
              ref_skin)]
    for name, args, ref in cases:
        nl = gpu.build(*args)
        assert getattr(nl.offsets, "__cuda_ndarray__", False), name
        assert getattr(nl.indices, "__cuda_ndarray__", False), name
        got = nl.to_host()
        host = tuple(a.copy_to_host() if hasattr(a, "copy_to_host") else a for a in args)
        want = cpu.build(*host)
        assert want.to_host() is want
        assert got.offsets.dtype == np.int64 and got.indices.dtype == np.int32, name
        assert nl.n_pairs == want.n_pairs == len(got.indices), name
        # the CPU's list exactly: the same rows, in the same order
        assert np.array_equal(got.offsets, want.offsets), name
        assert np.array_equal(got.indices, want.indices), name
        # and, as sets, the brute-force pairs (no duplicates)
        rows = np.repeat(np.arange(n), np.diff(got.offsets))
        listed = np.zeros((n, n), dtype=bool)
        listed[rows, got.indices] = True
        assert listed.sum() == len(got.indices), name
        assert np.array_equal(listed, ref), name
        assert listed[far[0], far[1]] and listed[far[1], far[0]], "the pair out there is missed"
    # the grid's buffers follow a change in the number of particles
    sub = np.ascontiguousarray(pos[:150])
    got = gpu.build(sub, 2.5 * h).to_host()
    want = cpu.build(sub, 2.5 * h)
    assert np.array_equal(got.offsets, want.offsets) and np.array_equal(got.indices, want.indices)
    try:
        gpu.build(pos, cell * 1.001)
    except ValueError as exc:
        assert "exceeds the cell size" in str(exc)
    else:
        raise AssertionError("a radius above the cell size was accepted")
    print("ok")
""")

SCAN = textwrap.dedent("""
    import numpy as np
    from numba import cuda
    from overwash.cuda_neighbours import THREADS, exclusive_scan, inclusive_scan

    assert THREADS == 128
    rng = np.random.default_rng(0)
    for size, threads in [(1, THREADS), (127, THREADS), (128, THREADS), (129, THREADS),
                          (1000, THREADS), (100, 4)]:  # 100 in blocks of 4: three levels
        x = rng.integers(0, 2**40, size).astype(np.int64)
        out = cuda.device_array(size + 1, dtype=np.int64)
        exclusive_scan(cuda.to_device(x), out, threads)
        want = np.concatenate([[0], np.cumsum(x)])
        assert np.array_equal(out.copy_to_host(), want), (size, threads)
        if size in (129, 100):  # in place, as the recursion scans the blocks' sums
            d = cuda.to_device(x)
            inclusive_scan(d, d, threads)
            assert np.array_equal(d.copy_to_host(), np.cumsum(x)), (size, threads)
    print("ok")
""")

SORT = textwrap.dedent("""
    import numpy as np
    from numba import cuda
    from overwash.cuda_neighbours import sort_within_cells

    # the atomics of the scatter hand out a cell's slots in no set order (the simulator runs
    # the threads in turn, so the build alone would not show a missing sort): scrambled cells
    rng = np.random.default_rng(1)
    sizes = rng.integers(0, 12, 300)
    sizes[[5, 77]] = [0, 60]
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    order = rng.permutation(int(start[-1])).astype(np.int64)
    want = np.concatenate([np.sort(order[a:b]) for a, b in zip(start[:-1], start[1:])])
    assert not np.array_equal(order, want)
    d = cuda.to_device(order)
    sort_within_cells(cuda.to_device(start), d)
    assert np.array_equal(d.copy_to_host(), want)
    print("ok")
""")


def _run(script):
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip().endswith("ok"), r.stdout[-2000:]


def test_cuda_neighbour_list_equals_the_cpu_list_under_the_simulator():
    _run(NEIGHBOURS)


def test_prefix_scan_matches_cumsum_under_the_simulator():
    _run(SCAN)


def test_sort_within_cells_under_the_simulator():
    _run(SORT)
