"""Cost per step and resident memory per particle against N, in the T = 1.5 s wave basin.

    python bench/scaling.py --n 10000 30000 100000 300000 1000000 --steps 10

For each N, a fresh child process (`python bench/scaling.py --child N --steps K`) builds
cases/wave_T1.5.toml at the dx that gives about N particles (fluid + boundary; the same
build() as bench/step.py), runs --warmup steps, then times --steps steps from the start of the
run (paddle moving, water at rest) and reports its mean time per step with the breakdown of
ISPHStep.stats.timings, the PPE iterations and its peak resident memory (ru_maxrss). One
process per N, so each peak belongs to that N alone.

Before the basin is built the child runs a few steps of a tiny basin (about 2000 particles), so
that the JIT-compiled code is loaded; the resident memory after that is the child's baseline
(interpreter, numpy, scipy, numba and the compiled kernels). Memory per particle is reported
two ways: peak RSS / N (`bytes_per_particle`, what the process needs per particle, baseline
included, so it is too high at small N) and (peak RSS - baseline) / N (the increment, for
information).

The parent first runs one throwaway child on the tiny basin, which fills numba's on-disk
cache, so that no measured child compiles. It then prints a table, the least-squares slope of log(time per step) against log(N) over
all N, and ends with `slope=<number>` and `bytes_per_particle=<number>` (at the largest N).
A benchmark, not a test.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _common import WAVE_CASE, build, header, jit_warmup, peak_rss_bytes, rss_bytes

DEFAULT_N = [10_000, 30_000, 100_000, 300_000, 1_000_000]
TINY_N = 2000


def child(n_target: int, steps: int, warmup: int, case_path: Path) -> int:
    from overwash.bodies.paddle import PaddleMotion
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep

    rss_imports = rss_bytes()
    jit_warmup(case_path, TINY_N)  # compiled (or cache-loaded) code: part of the baseline
    rss_base = rss_bytes()

    case = build(n_target, case_path)
    p = build_particles(case)
    rss_particles = rss_bytes()
    step = ISPHStep(case, p, PaddleMotion(case.geometry.paddle))
    rss_step = rss_bytes()
    t = 0.0
    walls, iters, dts, rebuilt = [], [], [], 0
    parts: dict[str, float] = {}
    for k in range(warmup + steps):
        dt, _ = step.stable_dt()
        t0 = time.perf_counter()
        s = step.advance(t, dt)
        wall = time.perf_counter() - t0
        t += dt
        if k >= warmup:
            walls.append(wall)
            iters.append(s.iterations)
            dts.append(dt)
            rebuilt += int(s.rebuilt)
            for key, v in s.timings.items():
                parts[key] = parts.get(key, 0.0) + v / steps
    import numba

    out = {"n": p.n, "n_fluid": p.n_fluid, "dx": case.resolution.dx, "steps": len(walls),
           "s_per_step": float(np.mean(walls)), "ppe_iterations": float(np.mean(iters)),
           "mean_dt": float(np.mean(dts)), "amg_rebuilds": rebuilt, "timings": parts,
           "rss_imports": rss_imports, "rss_base": rss_base, "rss_particles": rss_particles,
           "rss_step": rss_step, "peak_rss": peak_rss_bytes(), "threads": numba.get_num_threads()}
    print("result=" + json.dumps(out))
    return 0


def run_child(n: int, a) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(n), "--steps",
           str(a.steps), "--warmup", str(a.warmup), "--case", str(a.case)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"child for N = {n} failed (exit {r.returncode}): {tail[0]}")
    for line in r.stdout.splitlines():
        if line.startswith("result="):
            return json.loads(line[len("result="):])
    raise RuntimeError(f"child for N = {n} printed no result line")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=float, nargs="+", default=DEFAULT_N,
                    help="target numbers of particles (default 1e4 3e4 1e5 3e5 1e6)")
    ap.add_argument("--steps", type=int, default=10, help="timed steps per N")
    ap.add_argument("--warmup", type=int, default=3, help="untimed steps before them")
    ap.add_argument("--case", type=Path, default=WAVE_CASE)
    ap.add_argument("--child", type=float, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child is not None:
        return child(int(a.child), a.steps, a.warmup, a.case)

    print(header())
    print(f"# case {a.case.name}, {a.steps} timed steps after {a.warmup} warm-up steps, one "
          f"process per N (NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')})")
    # one throwaway child first: it fills numba's on-disk cache, so that no measured child
    # compiles (compilation raises the resident memory by tens of MiB)
    t0 = time.perf_counter()
    run_child(TINY_N, argparse.Namespace(steps=1, warmup=0, case=a.case))
    print(f"#   JIT cache warm-up child (N ~ {TINY_N}): {time.perf_counter() - t0:.1f} s", flush=True)
    rows = []
    for n in sorted(int(x) for x in a.n):
        r = run_child(n, a)
        rows.append(r)
        print(f"#   N = {r['n']} done: {r['s_per_step']:.4f} s/step, child threads {r['threads']}",
              flush=True)
    mib = 1024.0 ** 2
    print()
    print(f"{'N':>9} {'fluid':>9} {'dx [m]':>9} {'s/step':>9} {'p-steps/s':>10} {'PPE it':>7} "
          f"{'peak MiB':>9} {'base MiB':>9} {'built MiB':>9} {'B/part':>8} {'incr B/p':>9}")
    for r in rows:
        n = r["n"]
        print(f"{n:>9d} {r['n_fluid']:>9d} {r['dx']:>9.5f} {r['s_per_step']:>9.4f} "
              f"{n / r['s_per_step']:>10.3g} {r['ppe_iterations']:>7.1f} "
              f"{r['peak_rss'] / mib:>9.1f} {r['rss_base'] / mib:>9.1f} {r['rss_particles'] / mib:>9.1f} "
              f"{r['peak_rss'] / n:>8.0f} {(r['peak_rss'] - r['rss_base']) / n:>9.0f}")
    print("(peak: ru_maxrss of the child; base: RSS after imports and the tiny JIT warm-up; built: "
          "RSS after building the particles, before the step object and stepping; B/part = peak / N; "
          "incr B/p = (peak - base) / N)")
    print()
    print("breakdown of the time per step [s] (ISPHStep.stats.timings):")
    keys = ["neighbours", "predictor", "assemble", "pressure_solve", "corrector"]
    print(f"{'N':>9} " + " ".join(f"{k:>14}" for k in keys) + f" {'AMG rebuilds':>13}")
    for r in rows:
        tm = r["timings"]
        print(f"{r['n']:>9d} " + " ".join(f"{tm.get(k, 0.0):>14.4f}" for k in keys)
              + f" {r['amg_rebuilds']:>13d}")
    print()
    ns = np.array([r["n"] for r in rows], float)
    cost = np.array([r["s_per_step"] for r in rows], float)
    if len(rows) >= 2:
        slope = float(np.polyfit(np.log(ns), np.log(cost), 1)[0])
    else:
        slope = float("nan")
    last = rows[-1]
    print(f"log-log slope of time per step against N (least squares over {len(rows)} N): "
          f"{slope:.3f} (1 = linear)")
    print(f"resident memory at the largest N = {last['n']}: peak {last['peak_rss'] / mib:.1f} "
          f"MiB, baseline after imports and JIT {last['rss_base'] / mib:.1f} MiB, after building "
          f"particles {last['rss_particles'] / mib:.1f} MiB; increment "
          f"{(last['peak_rss'] - last['rss_base']) / last['n']:.0f} bytes/particle")
    print(f"slope={slope:.4g}")
    print(f"bytes_per_particle={last['peak_rss'] / last['n']:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
