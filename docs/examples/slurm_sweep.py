"""Run an overwash sweep on a Slurm cluster through dask-jobqueue (pip install dask-jobqueue).

    python docs/examples/slurm_sweep.py docs/examples/sweep_periods.toml runs/sweeps/periods

Run it where it may stay alive for the whole sweep (a login node under tmux/screen, or a small
long job): it submits the worker jobs, hands them the members and writes the summary. If it
or a worker job dies, run it again: finished members are skipped, the others resume from their
last checkpoint.
"""
import sys

from dask_jobqueue import SLURMCluster

from overwash.sweep import load_sweep, run_sweep

THREADS = 4  # Numba threads per member = cores per worker job

cluster = SLURMCluster(
    # one Dask thread per job (one member at a time); the job books THREADS cores for the
    # member's Numba threads
    cores=1, processes=1, job_cpu=THREADS, memory="16GB", walltime="12:00:00",
    job_script_prologue=[f"export NUMBA_NUM_THREADS={THREADS}", "source ~/venvs/overwash/bin/activate"],
)
cluster.scale(jobs=8)  # 8 worker jobs, i.e. 8 members at a time
try:
    run_sweep(load_sweep(sys.argv[1]), sys.argv[2], scheduler=cluster.scheduler_address)
finally:
    cluster.close()
