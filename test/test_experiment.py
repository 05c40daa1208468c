"""``lightplace experiment``: the quick path end to end on a tiny panel, and resuming."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lightplace_ros.cli import main
from lightplace_ros.experiments import runner
from lightplace_ros.experiments.results import ResultsFile, run_key
from lightplace_ros.experiments.studies import Panel, all_runs, study_arms
from lightplace_ros.experiments.summary import improvement, system_arm

pytestmark = pytest.mark.timeout(120)

TINY = Panel(envs=1, seeds=1, steps=3)


def data_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_studies_share_identical_runs():
    arms = study_arms(["all"])
    runs = all_runs(arms, Panel(envs=2, seeds=2, steps=100))
    assert len(runs) == len(set(runs))
    per_arm = sum(len(a.runs(Panel(envs=2, seeds=2, steps=100))) for a in arms)
    # model GP+Every 10 = level-A baseline, FG+Every 10 in model and trigger, Logprob 1.07 = A/proposed
    assert per_arm - len(runs) == 3 * 4
    assert {a.settings.placer for a in arms if not a.label.endswith("improved")} == {"nelder-mead"}
    assert system_arm(arms, "B", "improved").settings.placer == "improved"


def test_quick_path_writes_csv_figures_summary_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "exp"
    argv = ["experiment", "model", "--quick", "--steps", "3", "--out", str(out), "--workers", "2",
            "--no-progress"]
    assert main(argv) == 0
    rows = data_rows(out / "runs.csv")
    assert len(rows) == 2 and {r["model"] for r in rows} == {"factor-graph", "gp"}
    assert all(len(eval(r["rmse_per_step"])) == 3 for r in rows)
    assert (out / "model_rmse.png").stat().st_size > 1000
    summary = (out / "summary.md").read_text()
    assert "Model study" in summary and "2 of 2 runs finished" in summary

    # a second run executes nothing
    calls = []
    monkeypatch.setattr(runner, "run_one", lambda s: calls.append(s) or pytest.fail("re-ran"))
    assert main(argv[:-3] + ["--workers", "1", "--no-progress"]) == 0
    assert calls == [] and len(data_rows(out / "runs.csv")) == 2


def test_partially_finished_csv_runs_only_the_missing_runs(tmp_path, monkeypatch):
    results = ResultsFile(tmp_path / "runs.csv")
    runs = all_runs(study_arms(["model"]), TINY)
    first = runner.run_missions(runs, results, workers=1, progress=False)
    assert first.executed == 2 and first.skipped == 0
    text = results.path.read_text().splitlines(keepends=True)
    # keep the header and the first row; then a row cut off mid-write by a kill
    results.path.write_text(text[0] + text[1] + text[2][: len(text[2]) // 2])
    executed = []
    real = runner.run_one
    monkeypatch.setattr(runner, "run_one", lambda s: executed.append(s) or real(s))
    second = runner.run_missions(runs, results, workers=1, progress=False)
    assert second.executed == 1 and second.skipped == 1
    assert [run_key(s) for s in executed] == [run_key(runs[1])]
    rows = data_rows(results.path)
    assert [r["key"] for r in rows] == [run_key(s) for s in runs]
    assert rows[0]["finished_at"] == text[1].split(",")[-3]  # the kept row untouched


def test_killed_experiment_resumes_without_redoing_runs(tmp_path):
    out = tmp_path / "exp"
    cmd = [sys.executable, "-m", "lightplace_ros.cli", "experiment", "model", "--envs", "1",
           "--seeds", "4", "--steps", "3", "--workers", "1", "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    csv_path = out / "runs.csv"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and len(data_rows(csv_path)) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = data_rows(csv_path)
    assert 2 <= len(before) < 8
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    after = data_rows(csv_path)
    assert after[: len(before)] == before
    assert len(after) == 8 == len({r["key"] for r in after})
    assert f"ran {8 - len(before)}, skipped {len(before)}" in done.stderr


def test_improvement_is_median_over_environments_of_seed_medians():
    arms = study_arms(["system"])
    panel = Panel(envs=2, seeds=3, steps=100)
    base, prop = system_arm(arms, "A", "baseline"), system_arm(arms, "A", "proposed")
    rows = {}
    values = {("base", 1): [10, 10, 40], ("prop", 1): [9, 9, 1], ("base", 2): [10, 20, 30],
              ("prop", 2): [20, 22, 24]}
    for name, arm in (("base", base), ("prop", prop)):
        for s in arm.runs(panel):
            rows[run_key(s)] = {"settings": s,
                                "final_rmse": values[name, s.env_seed][s.seed]}
    med, per_env = improvement(prop, base, panel, rows)
    assert per_env == pytest.approx({1: 10.0, 2: -10.0})
    assert med == pytest.approx(0.0)


def test_results_from_before_a_setting_existed_still_load_and_resume(tmp_path):
    """docs/results/runs.csv has no fixed_brightness column: its rows keep their keys (the
    default stays out of the key), read as the default, and take new default-setting rows; a
    run with the new setting changed cannot go into that file."""
    from dataclasses import asdict, replace

    from lightplace_ros.core.mission import MissionResult, MissionSettings
    from lightplace_ros.experiments.results import result_row

    committed = Path(__file__).resolve().parents[1] / "docs" / "results" / "runs.csv"
    old = tmp_path / "runs.csv"
    with open(committed, newline="") as src, open(old, "w", newline="") as dst:
        dst.write(src.readline())
        dst.write(src.readline())   # the header and one row
    assert "fixed_brightness" not in old.read_text().splitlines()[0]
    (key, row), = ResultsFile(old).load().items()
    assert row["settings"].fixed_brightness == 0.0 and run_key(row["settings"]) == key
    assert "fixed_brightness" not in key
    assert "fixed_brightness=1.0" in run_key(replace(row["settings"], fixed_brightness=1.0))

    settings = MissionSettings(level="A", steps=1)
    done = MissionResult(settings=asdict(settings), final_rmse=1.0, rmse_per_step=[1.0],
                         placement_steps=[0], path=[0, 1], final_configuration={},
                         log_likelihood_per_step=[0.0], placement_objectives=[0.0],
                         wall_seconds=1.0, component_seconds={"placement": 0.5})
    ResultsFile(old).append(result_row(done))
    assert set(ResultsFile(old).load()) == {key, run_key(settings)}
    fixed = replace(settings, fixed_brightness=1.0)
    done.settings = asdict(fixed)
    with pytest.raises(ValueError, match="no column for fixed_brightness"):
        ResultsFile(old).append(result_row(done))
