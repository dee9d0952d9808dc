"""The shipped case files load, and overrides reach the validated case."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from overwash.case import CaseError, load_case, loads_case

CASES = Path(__file__).parents[1] / "cases"
CASE_FILES = sorted(CASES.glob("*.toml"))


def test_expected_cases_exist():
    names = {p.stem for p in CASE_FILES}
    assert {"default", "still_water", "wave_T1.2", "wave_T1.5", "wave_T1.2_small", "wave_T1.5_small"} <= names


@pytest.mark.parametrize("path", CASE_FILES, ids=lambda p: p.stem)
def test_case_loads(path: Path):
    case = load_case(path)
    assert case.name == path.stem
    assert case.description and "\n" not in case.description


@pytest.mark.parametrize("period", [1.2, 1.5])
@pytest.mark.parametrize("small", [False, True])
def test_paper_basin(period: float, small: bool):
    case = load_case(CASES / f"wave_T{period}{'_small' if small else ''}.toml")
    pd = case.geometry.paddle
    assert pd.x == 0 and pd.bottom == 0 and pd.top == 1.6 and pd.motion == "sinusoidal"
    assert pd.period == period and pd.stroke == (0.01 if small else 0.1)
    assert case.resolution.dx == 0.01 and case.fluid.viscosity == 1e-3
    assert math.isclose(case.output.snapshot_interval, period / 4)
    assert case.output.pressure_probes == [(2.0, 0.0), (4.0, 0.0)]
    # The wall starts behind the paddle (whose face moves over [0, 2S]) and the beach slope
    # is 1.6 / 4, from x = 5 m in the paper's basin and from 8 m in the small-amplitude cases'
    # (their gauges to x = 3.5 m, their end when a reflection from the toe could reach it).
    (wall,) = case.geometry.wall
    assert wall.polyline[0][0] < 0 and wall.solid_side == "right"
    toe = 8.0 if small else 5.0
    assert (toe, 0.0) in wall.polyline and (toe + 4.0, 1.6) in wall.polyline
    if small:
        assert case.output.gauges == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
        from overwash.validate import wave_end_time
        assert abs(case.time.end_time - wave_end_time(case.name)) < 0.1
    else:
        assert math.isclose(case.time.end_time, 6 * period)
        assert case.output.gauges == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]


def _right_normal(a, b):
    # Right of the direction of travel a -> b.
    dx, dy = b[0] - a[0], b[1] - a[1]
    return dy, -dx


def test_solid_side_points_out_of_the_water():
    # For every wall segment, the solid side's normal must point away from the fluid polygon's
    # centroid: checks the "right of the direction of travel" orientation of each case.
    for path in CASE_FILES:
        case = load_case(path)
        poly = case.geometry.fluid[0].polygon[:-1]
        cx = sum(p[0] for p in poly) / len(poly)
        cy = sum(p[1] for p in poly) / len(poly)
        for wall in case.geometry.wall:
            sign = 1 if wall.solid_side == "right" else -1
            for a, b in zip(wall.polyline[:-1], wall.polyline[1:]):
                nx, ny = _right_normal(a, b)
                mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
                assert sign * (nx * (mx - cx) + ny * (my - cy)) > 0, (path.name, a, b)


def test_still_water_has_no_paddle():
    case = load_case(CASES / "still_water.toml")
    assert case.geometry.paddle is None
    assert len(case.output.pressure_probes) == 4


def test_override_takes_effect():
    case = load_case(CASES / "wave_T1.5.toml", overrides={"resolution.dx": 0.02})
    assert case.resolution.dx == 0.02
    assert math.isclose(case.h, 1.2 * 0.02)


def test_override_is_validated():
    with pytest.raises(CaseError, match=r"resolution\.dx:"):
        load_case(CASES / "default.toml", overrides={"resolution.dx": -1.0})


def test_none_override_is_ignored():
    case = load_case(CASES / "default.toml", overrides={"resolution.dx": None})
    assert case.resolution.dx == 0.025


def test_integer_accepted_for_float():
    text = (CASES / "still_water.toml").read_text().replace("end_time = 5.0", "end_time = 5")
    case = loads_case(text)
    assert case.time.end_time == 5.0 and isinstance(case.time.end_time, float)


def test_motion_file_resolved_relative_to_case(tmp_path: Path):
    (tmp_path / "motion.csv").write_text("t,x\n0,0\n1,0.01\n2,0.0\n")
    text = (CASES / "default.toml").read_text().replace('motion = "sinusoidal"', 'motion = "file"\nfile = "motion.csv"')
    (tmp_path / "c.toml").write_text(text)
    case = load_case(tmp_path / "c.toml")
    assert case.geometry.paddle.file == tmp_path / "motion.csv"


def test_case_reference_doc_matches_schema():
    from overwash.case.reference import reference

    doc = (Path(__file__).resolve().parents[1] / "docs" / "case-reference.md").read_text()
    assert doc.strip() == reference().strip(), "regenerate: python -m overwash.case.reference > docs/case-reference.md"


def test_dam_break_is_pysphs_geometry():
    # bench/vs_pysph.py compares this case with PySPH's dam_break_2d.py: a 1 m x 2 m column
    # against the left wall of a 4 m x 4 m tank open at the top, rho0 1000, g 9.81, to 0.6 s
    case = load_case(CASES / "dam_break.toml")
    assert case.fluid.density == 1000.0 and case.fluid.gravity == 9.81
    (region,) = case.geometry.fluid
    assert region.polygon == [(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0), (0.0, 0.0)]
    (wall,) = case.geometry.wall
    assert wall.polyline == [(0.0, 4.0), (0.0, 0.0), (4.0, 0.0), (4.0, 4.0)]
    assert wall.solid_side == "right"
    assert case.geometry.paddle is None and not case.geometry.plates
    assert case.resolution.dx == 0.03 and case.time.end_time == 0.6
