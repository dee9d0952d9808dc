"""`overwash validate --quick` passes (it runs in CI), prints one table, and its exit status
follows the checks; the cases it ships are the ones in cases/."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from overwash.validate import QUICK, Check, case_path, format_table

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["still_water", "wave_T1.5_small", "wave_T1.2_small"])
def test_packaged_validation_cases_match_cases_dir(name):
    assert case_path(name).read_text() == (ROOT / "cases" / f"{name}.toml").read_text()


def test_table_and_failure():
    checks = [Check("a", 1.0, 1.0, "1 %", True), Check("b", 2.0, 1.0, "1 %", False)]
    text = format_table(checks)
    lines = text.splitlines()
    assert lines[0].split() == ["check", "measured", "reference", "tolerance", "result"]
    assert lines[2].endswith("pass") and lines[3].endswith("FAIL")
    assert lines[-1] == "1 of 2 checks passed"


def test_validate_quick(tmp_path):
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "2")}
    r = subprocess.run([sys.executable, "-m", "overwash.cli", "validate", "--quick", "--out",
                        str(tmp_path)], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith(("still water", "wave_"))]
    assert len(rows) == 4 + 2 * len(QUICK.wave_cases)
    assert all(ln.rstrip().endswith("pass") for ln in rows)
    assert r.stdout.strip().endswith(f"{len(rows)} of {len(rows)} checks passed")
