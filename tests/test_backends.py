"""The backend value: the CUDA backend's step against the CPU backend's, under numba's CUDA
simulator, on a small wave case with a paddle and a small plate case (10 steps each); the
device choice on the command line; a checkpoint of one backend resumed on the other.

The simulator runs the CUDA launchers' threads in Python over the same per-particle bodies, so
the two backends must agree to round-off (the same arithmetic in the same order: expected
bit for bit, asserted to 1e-12 of each field's scale). It checks the launchers, the bundles and
the step's use of the backend, not the GPU's code generation, which needs a GPU.
"""
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import sys
    import numba
    import numpy as np
    from overwash.case import loads_case
    from overwash.simulation import Simulation

    WAVE = '''
    name = "small_wave"
    [resolution]
    dx = 0.04
    [[geometry.fluid]]
    polygon = [[0.0, 0.0], [1.2, 0.0], [1.2, 0.2], [0.0, 0.2], [0.0, 0.0]]
    [[geometry.wall]]
    polyline = [[-0.1, 0.0], [1.2, 0.0], [1.2, 0.4]]
    solid_side = "right"
    [geometry.paddle]
    x = 0.0
    bottom = 0.0
    top = 0.4
    motion = "sinusoidal"
    stroke = 0.02
    period = 0.8
    [time]
    end_time = 0.02
    max_dt = 2.0e-3
    [output]
    snapshots = false
    '''
    PLATE = '''
    name = "small_plate"
    [resolution]
    dx = 0.02
    [[geometry.fluid]]
    polygon = [[0.0, 0.0], [0.8, 0.0], [0.8, 0.16], [0.0, 0.16], [0.0, 0.0]]
    [[geometry.wall]]
    polyline = [[0.0, 0.4], [0.0, 0.0], [0.8, 0.0], [0.8, 0.4]]
    solid_side = "right"
    [geometry.plate]
    length = 0.3
    thickness = 0.02
    density = 500.0
    youngs_modulus = 25.0e6
    x0 = 0.4
    draft = 0.0
    [solver]
    surface_pressure = "offset"
    [time]
    end_time = 0.02
    max_dt = 2.0e-3
    [output]
    snapshots = false
    '''
    numba.set_num_threads(1)
    worst = 0.0
    for name, text in (("wave", WAVE), ("plate", PLATE)):
        states = {}
        for device in ("cpu", "cuda"):
            case = loads_case(text, overrides={"solver.device": device})
            sim = Simulation(case, sys.argv[1] + f"/{name}_{device}", progress=False)
            sim.run()
            states[device] = sim
        a, b = states["cpu"], states["cuda"]
        assert a.iteration == b.iteration >= 10, (a.iteration, b.iteration)
        assert np.abs(a.particles.vel[:a.particles.n_fluid]).max() > 0, "nothing moved"
        for field in ("pos", "vel", "pressure"):
            x, y = getattr(a.particles, field), getattr(b.particles, field)
            worst = max(worst, float(np.abs(x - y).max() / np.abs(x).max()))
        if name == "plate":
            pa, pb = a.step.plates.bodies[0], b.step.plates.bodies[0]
            qa, qb = np.asarray(pa.q), np.asarray(pb.q)
            assert np.abs(qa).max() > 0, "the plate did not move"
            worst = max(worst, float(np.abs(qa - qb).max() / np.abs(qa).max()))
    # a checkpoint of one backend resumed on the other: from the CPU run's checkpoint at
    # 0.008 s on the CUDA backend, from that one's checkpoint at 0.016 s on the CPU again,
    # to 0.024 s, against the CPU run straight through
    import shutil
    from pathlib import Path
    from overwash.checkpoint import list_checkpoints
    base = Path(sys.argv[1])
    ref = Simulation(loads_case(WAVE, overrides={"output.checkpoint_interval": 0.008,
                                                 "output.checkpoints_kept": 10,
                                                 "time.end_time": 0.024}),
                     base / "ref", progress=False)
    ref.run()
    source = list_checkpoints(base / "ref")[0]  # t = 0.008 s
    for device in ("cuda", "cpu"):
        hop = base / f"hop_{device}"
        (hop / "checkpoints").mkdir(parents=True)
        shutil.copy2(source, hop / "checkpoints" / source.name)
        shutil.copy2(base / "ref" / "case.toml", hop / "case.toml")
        sim = Simulation.resume(hop, progress=False, overrides={"solver.device": device})
        assert sim.step.solver.device == device
        sim.run()
        source = list_checkpoints(hop)[-2]  # the CUDA run's checkpoint at 0.016 s
    assert sim.iteration == ref.iteration and abs(sim.t - ref.t) < 1e-12
    worst_resume = 0.0
    for field in ("pos", "vel", "pressure"):
        x, y = getattr(ref.particles, field), getattr(sim.particles, field)
        worst_resume = max(worst_resume, float(np.abs(x - y).max() / np.abs(x).max()))
    print(f"worst_resume={worst_resume:.3e}")
    print(f"worst={worst:.3e}")
""")


def test_cuda_backend_steps_as_the_cpu_backend_under_the_simulator(tmp_path):
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    worst = float(r.stdout.strip().split("worst=")[-1])
    assert worst <= 1e-12, worst
    # checkpoints hold host copies of the step's state: a run hops between backends
    worst_resume = float(r.stdout.split("worst_resume=")[1].split()[0])
    assert worst_resume <= 1e-12, worst_resume


def test_device_cuda_without_a_gpu_is_one_line_and_exit_2(tmp_path):
    from overwash.backends import cuda_status

    if cuda_status() is None:
        pytest.skip("this machine can run CUDA kernels")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    r = subprocess.run([sys.executable, "-m", "overwash.cli", "run", "--device", "cuda",
                        "--end-time", "0.01", "--out", str(tmp_path / "r"), "--no-progress"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "solver.device" in lines[0] and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "overwash.cli", "run", "--device", "tpu",
                        "--end-time", "0.01", "--out", str(tmp_path / "r2"), "--no-progress"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "solver.device" in r.stderr and "Traceback" not in r.stderr


def test_resume_on_cuda_without_a_gpu_is_one_line_and_exit_2(tmp_path):
    """`resume --device cuda`, and a checkpoint of a run made with solver.device = 'cuda'
    resumed without --device, on a machine without a GPU: one line and exit 2, the run
    directory untouched."""
    import h5py

    from overwash.backends import cuda_status
    from overwash.checkpoint import list_checkpoints

    if cuda_status() is None:
        pytest.skip("this machine can run CUDA kernels")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    env["NUMBA_NUM_THREADS"] = "1"
    out = tmp_path / "r"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "overwash.cli", *args, "--no-progress"],
                              capture_output=True, text=True, env=env, timeout=300)

    from overwash.cli import default_case_path

    case = tmp_path / "case.toml"
    case.write_text(default_case_path().read_text().replace(
        "[output]", "[output]\ncheckpoint_interval = 0.01", 1))
    r = cli("run", str(case), "--dx", "0.05", "--end-time", "0.02", "--out", str(out))
    assert r.returncode == 0, r.stderr
    r = cli("resume", str(out), "--end-time", "0.04", "--device", "cuda")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "cuda" in lines[0], r.stderr
    # the checkpoint that a run on the CUDA backend writes names its device in the case
    ckpt = list_checkpoints(out)[-1]
    with h5py.File(ckpt, "r+") as f:
        text = f.attrs["case_toml"]
        cuda = (text.replace('device = "cpu"', 'device = "cuda"', 1) if 'device = "cpu"' in text
                else text + '\n[solver]\ndevice = "cuda"\n')
        assert cuda != text
        f.attrs["case_toml"] = cuda
    before = sorted(p.name for p in out.rglob("*"))
    r = cli("resume", str(out), "--end-time", "0.04")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "solver.device" in lines[0], r.stderr
    assert sorted(p.name for p in out.rglob("*")) == before


VCYCLE_SCRIPT = textwrap.dedent("""
    import sys
    import numba
    import numpy as np
    from overwash.case import loads_case
    from overwash.simulation import Simulation
    WAVE = sys.argv[2]
    numba.set_num_threads(1)
    states = {}
    for device in ("cpu", "cuda"):
        case = loads_case(WAVE, overrides={"solver.device": device, "solver.tolerance": 1e-10})
        sim = Simulation(case, sys.argv[1] + f"/vcycle_{device}", progress=False)
        sim.step.solver.max_coarse = 20  # a hierarchy of several levels on this small system
        sim.run()
        print(f"levels_{device}={len(sim.step.solver._ml.levels)}")
        states[device] = sim
    a, b = states["cpu"], states["cuda"]
    assert a.iteration == b.iteration >= 10, (a.iteration, b.iteration)
    worst = 0.0
    for field in ("pos", "vel", "pressure"):
        x, y = getattr(a.particles, field), getattr(b.particles, field)
        worst = max(worst, float(np.abs(x - y).max() / np.abs(x).max()))
    print(f"worst={worst:.3e}")
""")


def test_cuda_backend_with_a_multilevel_pressure_solve_under_the_simulator(tmp_path):
    """The step on both backends with the pressure solve's V-cycle over several levels (the
    test above is below the coarsest size, so its solve is the dense coarse one): the GPU's
    Jacobi-smoothed cycle and the CPU's own smoother take different paths to the solution, so
    the states agree to the solve's tolerance, not to the bit. With the relative residual at
    1e-10 the pressure differs by at most about that share of its scale, and ten steps carry
    it into the velocities and positions: asserted to 1e-8 of each field's scale."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
    wave = SCRIPT.split("WAVE = '''")[1].split("'''")[0]  # the small wave case above
    r = subprocess.run([sys.executable, "-c", VCYCLE_SCRIPT, str(tmp_path), wave], env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    levels = {d: int(r.stdout.split(f"levels_{d}=")[1].split()[0]) for d in ("cpu", "cuda")}
    assert levels["cpu"] > 1 and levels["cuda"] > 1, levels
    worst = float(r.stdout.strip().split("worst=")[-1])
    assert worst <= 1e-8, worst
