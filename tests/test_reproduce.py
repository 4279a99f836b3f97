"""cosim.reproduce: the committed tables in docs/results are the ones the command writes."""

import csv
import math
from pathlib import Path

import pytest

from cosim.errors import InputError
from cosim.reproduce import STUDIES, main, reproduce, write_results_page

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _read(path: Path) -> list[list[str]]:
    with path.open() as f:
        return list(csv.reader(f))


def _close(ours: str, committed: str) -> bool:
    try:
        a, b = float(ours), float(committed)
    except ValueError:
        return ours == committed
    return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=0.01, abs_tol=1e-12)


def _matches_committed(study: str, tables: set[str], tmp_path) -> dict:
    result = reproduce(study, tmp_path)
    assert set(result["tables"]) == tables
    for name in result["tables"]:
        ours = _read(tmp_path / f"{study}_{name}.csv")
        committed = _read(RESULTS / f"{study}_{name}.csv")
        assert ours[0] == committed[0]
        assert len(ours) == len(committed)
        for row, ref in zip(ours[1:], committed[1:], strict=True):
            assert all(_close(a, b) for a, b in zip(row, ref, strict=True)), (row, ref)
    return result


def test_study_e_matches_committed_tables(tmp_path):
    _matches_committed("E", {"peak_to_peak", "tradeoff", "settling", "input"}, tmp_path)


def test_study_c_matches_committed_tables_and_fuzzy_beats_passive(tmp_path):
    """Ref C: the committed tables are the command's; on both roads the committed fuzzy
    controller's RMS acceleration is below passive, with its trade-off (deflection, road force,
    actuator force) beside it and the peak force within the source's 2000 N."""
    result = _matches_committed("C", {"response", "claims", "at_rest"}, tmp_path)
    rows = result["tables"]["response"]
    for road in ("sine 0.1 m, 1 Hz", "step 0.1 m"):
        by = {r["controller"]: r for r in rows if r["road"] == road}
        assert by["fuzzy"]["RMS acc (m/s^2)"] < by["passive"]["RMS acc (m/s^2)"]
        assert by["fuzzy, printed gains"]["RMS acc (m/s^2)"] < by["passive"]["RMS acc (m/s^2)"]
        assert 0.0 < by["fuzzy"]["peak |force| (N)"] <= 2000.0
        for column in ("RMS deflection (m)", "RMS road force (N)", "RMS force (N)"):
            assert math.isfinite(by["fuzzy"][column])


def test_results_page_lists_every_study(tmp_path):
    page = write_results_page(RESULTS, tmp_path / "results.md")
    text = page.read_text()
    for study in STUDIES.values():
        assert f"## {study.title}" in text
    for md in RESULTS.glob("*.md"):
        assert md.read_text() in text


def test_unknown_study(tmp_path):
    with pytest.raises(InputError):
        reproduce("Z", tmp_path)
    assert main("Z", tmp_path) == 2


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(set(STUDIES) - {"R"}))
def test_each_study_runs_quick(study, tmp_path):
    result = reproduce(study, tmp_path, quick=True)
    assert result["tables"] and result["figures"]
    for name in result["tables"]:
        assert (tmp_path / f"{study}_{name}.csv").is_file()
        assert (tmp_path / f"{study}_{name}.md").is_file()


@pytest.mark.slow
def test_road_study_runs_quick_and_meets_the_closed_forms(tmp_path):
    """The road-driving study, quick: braking at a constant deceleration a stops in v0^2/(2a) and
    moves m a h / L from the rear axle to the front (a rigid car in steady braking); on the
    circle each steady state's lateral acceleration is v^2/R and the road-wheel angle
    extrapolated to 0 g is the Ackermann angle L/R; the point contact reads the cleat itself, the
    enveloping tire a lower and longer effective road; straight, the driver holds the line."""
    result = reproduce("R", tmp_path, quick=True)
    t = result["tables"]
    parts = ("circle", "straight", "braking", "cleat", "lane_change")
    assert result["figures"] == sorted(f"R_{name}.png" for name in parts)
    (brake,) = t["braking"]
    demanded = brake["demanded deceleration (m/s^2)"]
    assert brake["measured deceleration (m/s^2)"] == pytest.approx(demanded, rel=0.01)
    assert brake["stopping distance (m)"] == pytest.approx(brake["v0^2/(2a) (m)"], rel=0.02)
    transfer = brake["m a h / L (N)"]
    assert brake["front axle load change (N)"] == pytest.approx(transfer, rel=0.03)
    assert brake["rear axle load change (N)"] == pytest.approx(-transfer, rel=0.03)
    assert brake["front slip (-)"] < 0.0 and brake["rear slip (-)"] < 0.0
    for point in t["circle_points"]:
        assert point["a_y (g)"] == pytest.approx(point["v^2/R (g)"], rel=0.01)
        assert point["max distance from the circle (m)"] < 0.05
    (circle,) = t["circle"]
    at_zero = circle["road-wheel angle at 0 g, fitted (deg)"]
    assert at_zero == pytest.approx(circle["Ackermann angle L/R (deg)"], abs=0.1)
    cleat = {row["contact"]: row for row in t["cleat"]}
    point, enveloped = cleat["point contact"], cleat["tandem-cam enveloping"]
    assert point["peak road under the tire (mm)"] == pytest.approx(point["cleat height (mm)"])
    assert enveloped["peak road under the tire (mm)"] < enveloped["cleat height (mm)"]
    assert enveloped["road above 1 mm over (mm)"] > 2 * enveloped["cleat length (mm)"]
    assert enveloped["peak tire load (N)"] < point["peak tire load (N)"]
    (straight,) = t["straight"]
    assert straight["max |lateral offset| (m)"] < 0.1
