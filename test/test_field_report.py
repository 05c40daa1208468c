"""``lightplace field-report`` (issue 33): field runs side by side, from small synthetic
run folders (no ROS). The table is checked against numbers computed here from the cells."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from lightplace_ros.core.field.field_report import (FieldReportError, IncomparableRuns,
                                                    room_facts, run_timing)
from lightplace_ros.core.field.field_result import field_result
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.settings import MissionSettings
from lightplace_ros.field_report import field_table, load_field_runs, write_field_report


def _write_run(folder, system="proposed", level="field", env_seed=1, bias=0.0, seed=0,
               placements=((0, 10.0, 70.0), (1, 500.0, 640.0)), cells=40):
    """A run folder with a field_result.json as the survey node writes it, measured =
    desired + bias + seeded noise over the first ``cells`` free cells."""
    scenario = make_scenario(level, env_seed, 0)
    world, rng = scenario.world, np.random.default_rng(seed)
    chosen = world.free_cells[:cells]
    index = world.free_index[chosen]
    measured = scenario.desired[index] + bias + rng.normal(0, 2.0, chosen.size)
    settings = MissionSettings.for_system(system, level=level, env_seed=env_seed, steps=70)
    n = 5 if level == "field-no-unknown" else 4
    configuration = {"positions": world.cell_centres[world.free_cells[-n:]].tolist(),
                     "brightness": [1.0] * n}
    result = field_result(world, desired=scenario.desired, belief_mean=scenario.desired,
                          belief_std=np.ones_like(scenario.desired), cells=chosen.tolist(),
                          measured=measured.tolist(), measured_variance=[1.0] * chosen.size,
                          unreached=[], route=None, seconds=100.0, configuration=configuration,
                          config_id=len(placements) - 1, settings=settings.__dict__.copy())
    result["timing"].update(run_timing({c: (a, b) for c, a, b in placements}, 0.0, 3000.0,
                                       3600.0))
    result.update(system=system, replacements=len(placements) - 1,
                  **room_facts(scenario, rehearsal=True))
    folder.mkdir(parents=True)
    (folder / "field_result.json").write_text(json.dumps(result))
    (folder / "run.yaml").write_text(yaml.safe_dump({"rehearsal": True, "system": system}))
    return folder, measured, scenario.desired[index]


@pytest.fixture
def four_runs(tmp_path):
    """The paper's four field runs: two systems x two rooms."""
    made = []
    for k, (system, level) in enumerate([("proposed", "field-no-unknown"), ("proposed", "field"),
                                         ("baseline", "field-no-unknown"), ("baseline", "field")]):
        made.append(_write_run(tmp_path / f"run_{k}", system, level, bias=k * 1.5, seed=k))
    return made


def test_the_table_holds_each_runs_own_numbers(four_runs, tmp_path):
    runs = load_field_runs([folder for folder, _, _ in four_runs])
    rows = field_table(runs)
    assert [(r["system"], r["level"]) for r in rows] == [
        ("proposed", "field-no-unknown"), ("proposed", "field"),
        ("baseline", "field-no-unknown"), ("baseline", "field")]
    for row, (folder, measured, desired) in zip(rows, four_runs):
        error = np.abs(measured - desired)
        assert row["folder"] == str(folder)
        assert row["rmse"] == pytest.approx(np.sqrt(np.mean(error ** 2)))
        assert row["median_abs_error"] == pytest.approx(np.median(error))
        assert row["upper_quartile_abs_error"] == pytest.approx(np.percentile(error, 75))
        assert row["max_abs_error"] == pytest.approx(error.max())
        assert row["cells_measured"] == 40 and row["replacements"] == 1
        assert row["operator_seconds"] == pytest.approx(60.0 + 140.0)
        assert row["run_seconds"] == pytest.approx(3600.0)
    paths = write_field_report(runs, tmp_path / "report", title="four runs")
    assert paths["figure"].stat().st_size > 10_000
    assert json.loads(paths["json"].read_text())["runs"] == json.loads(json.dumps(rows))
    text = paths["markdown"].read_text()
    assert "# four runs" in text and "baseline" in text and "3 min 20 s" in text
    assert "different cells" not in text    # all four measured the same 40 cells
    other, _, _ = _write_run(tmp_path / "fewer", cells=30)
    fewer = write_field_report(load_field_runs([four_runs[0][0], other]), tmp_path / "r2")
    assert "(30 cells in all of them, 40 in any)" in fewer["markdown"].read_text()


def test_runs_of_other_rooms_are_refused_naming_the_difference_and_both_folders(tmp_path):
    a, _, _ = _write_run(tmp_path / "a")
    b, _, _ = _write_run(tmp_path / "b", env_seed=2)          # other boxes and targets
    with pytest.raises(IncomparableRuns, match="other boxes") as refused:
        load_field_runs([a, b])
    assert str(a) in str(refused.value) and str(b) in str(refused.value)
    c, _, _ = _write_run(tmp_path / "c")
    result = json.loads((c / "field_result.json").read_text())
    result["desired_map"][3] += 5.0                            # same boxes, another desired map
    (c / "field_result.json").write_text(json.dumps(result))
    with pytest.raises(IncomparableRuns, match="different desired map"):
        load_field_runs([a, c])
    from lightplace_ros.core.light.scenario import LEVEL_DIR
    level = yaml.safe_load((LEVEL_DIR / "field.yaml").read_text())
    (tmp_path / "wide.yaml").write_text(yaml.safe_dump({**level, "grid": [14, 13]}))
    d, _, _ = _write_run(tmp_path / "d", level=str(tmp_path / "wide.yaml"))
    with pytest.raises(IncomparableRuns, match="different grid .13x13 at 0.35 m vs 14x13"):
        load_field_runs([a, d])
    (tmp_path / "unfinished").mkdir()
    with pytest.raises(FieldReportError, match="no field_result.json"):
        load_field_runs([a, tmp_path / "unfinished"])


def test_a_result_from_before_the_room_facts_is_read_with_its_room_rebuilt(tmp_path):
    a, measured, desired = _write_run(tmp_path / "a")
    result = json.loads((a / "field_result.json").read_text())
    for key in ("world", "desired_map", "target_lights", "unknown_lights", "level", "system"):
        result.pop(key)
    (a / "field_result.json").write_text(json.dumps(result))
    (a / "run.yaml").write_text(yaml.safe_dump({"rehearsal": False}))
    b, _, _ = _write_run(tmp_path / "b", system="baseline")
    rows = field_table(load_field_runs([a, b]))
    assert rows[0]["system"] == "proposed" and rows[0]["level"] == "field"
    assert rows[0]["rmse"] == pytest.approx(np.sqrt(np.mean((measured - desired) ** 2)))


def test_cli_refuses_in_one_line_before_making_the_out_folder(tmp_path):
    a, _, _ = _write_run(tmp_path / "a")
    b, _, _ = _write_run(tmp_path / "b", env_seed=3)
    proc = subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "field-report", str(a),
                           str(b), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("lightplace field-report: ") and "other boxes" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()
