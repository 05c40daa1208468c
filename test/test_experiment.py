"""``lightplace experiment``: the quick path end to end on a tiny panel, and resuming."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lightplace_ros.cli import main
from lightplace_ros.experiments import runner
from lightplace_ros.experiments.results import ResultsFile, run_key
from lightplace_ros.experiments.studies import Panel, all_runs, study_arms
from lightplace_ros.experiments.comparisons import compare, early_share, find_arm

pytestmark = pytest.mark.timeout(240)

TINY = Panel(envs=1, seeds=1, steps=3)


def data_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_studies_share_identical_runs():
    arms = study_arms(["all"])
    runs = all_runs(arms, Panel(envs=2, seeds=2, steps=100))
    assert len(runs) == len(set(runs))
    per_arm = sum(len(a.runs(Panel(envs=2, seeds=2, steps=100))) for a in arms)
    # per regime: FG + Every 10 in model and trigger study, Logprob 1.07 = A/improved
    assert per_arm - len(runs) == 2 * 2 * 4
    assert {a.regime for a in arms} == {"default", "dim-unknown"}
    # one strong placer for every arm of the component studies; the paper's for its systems
    assert {a.settings.placer for a in arms if a.study != "system"} == {"improved"}
    for regime in ("default", "dim-unknown"):
        assert find_arm(arms, "system", "B/improved", regime).settings.placer == "improved"
        for name in ("baseline", "proposed"):
            assert find_arm(arms, "system", f"C/{name}", regime).settings.placer == "nelder-mead"


def test_quick_path_writes_csv_figures_summary_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "exp"
    argv = ["experiment", "model", "--quick", "--steps", "3", "--regime", "default", "--out",
            str(out), "--workers", "2", "--no-progress"]
    assert main(argv) == 0
    rows = data_rows(out / "runs.csv")
    assert len(rows) == 2 and {r["model"] for r in rows} == {"factor-graph", "gp"}
    assert all(len(eval(r["rmse_per_step"])) == 3 for r in rows)
    for r in rows:   # reference points and metrics beside the final RMSE
        assert float(r["floor"]) <= float(r["oracle"]) < float(r["all_off"])
        gap = (float(r["all_off"]) - float(r["final_rmse"])) / (float(r["all_off"]) - float(r["oracle"]))
        assert float(r["gap_closed"]) == pytest.approx(gap)
    assert (out / "default_model_rmse.png").stat().st_size > 1000
    summary = (out / "summary.md").read_text()
    assert "Model study" in summary and "2 of 2 runs finished" in summary
    assert "Reference points" in summary and "Paper claims" in summary

    # a second run executes nothing
    calls = []
    monkeypatch.setattr(runner, "run_one", lambda s: calls.append(s) or pytest.fail("re-ran"))
    assert main(argv[:-3] + ["--workers", "1", "--no-progress"]) == 0
    assert calls == [] and len(data_rows(out / "runs.csv")) == 2


def test_partially_finished_csv_runs_only_the_missing_runs(tmp_path, monkeypatch):
    results = ResultsFile(tmp_path / "runs.csv")
    runs = all_runs(study_arms(["model"], ["default"]), TINY)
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
           "--seeds", "4", "--steps", "3", "--regime", "default", "--workers", "1",
           "--no-progress", "--out", str(out)]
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


def _synthetic(panel, values):
    arms = study_arms(["system"], ["default"])
    base = find_arm(arms, "system", "A/baseline", "default")
    prop = find_arm(arms, "system", "A/proposed", "default")
    rows = {}
    for name, arm in (("base", base), ("prop", prop)):
        for s in arm.runs(panel):
            rows[run_key(s)] = {"settings": s, "final_rmse": values[name, s.env_seed][s.seed]}
    return prop, base, rows


def test_comparison_is_median_over_environments_of_seed_medians():
    panel = Panel(envs=2, seeds=3, steps=100)
    values = {("base", 1): [10, 10, 40], ("prop", 1): [9, 9, 1], ("base", 2): [10, 20, 30],
              ("prop", 2): [20, 22, 24]}
    prop, base, rows = _synthetic(panel, values)
    c = compare(prop, base, panel, rows)
    assert c.per_env == pytest.approx({1: 10.0, 2: -10.0})
    assert c.estimate == pytest.approx(0.0) and c.pairs == 6
    assert c.low <= c.estimate <= c.high


def test_bootstrap_interval_of_the_comparison():
    """Every pair 20 % better: the interval is that point. Pairs drawn around a known
    improvement: the interval brackets it and is about as wide as the normal theory says."""
    panel = Panel(envs=5, seeds=5, steps=100)
    same = {(n, e): [100.0 if n == "base" else 80.0] * 5 for n in ("base", "prop") for e in range(1, 6)}
    prop, base, rows = _synthetic(panel, same)
    c = compare(prop, base, panel, rows)
    assert (c.estimate, c.low, c.high) == pytest.approx((20.0, 20.0, 20.0))
    rng = np.random.default_rng(7)
    noisy = {("base", e): [100.0] * 5 for e in range(1, 6)}
    noisy.update({("prop", e): list(100.0 - rng.normal(10.0, 4.0, 5)) for e in range(1, 6)})
    prop, base, rows = _synthetic(panel, noisy)
    c = compare(prop, base, panel, rows)
    assert c.low < 10.0 < c.high
    # the median of 5 environment medians of 5 draws: spread roughly 4 / sqrt(25) * 1.25^2
    assert 0.5 < (c.high - c.low) / (2 * 1.96) < 5.0


def test_early_share_counts_reconfigurations_in_the_first_half():
    rows = [{"placement_steps": [0, 3, 40, 60]}, {"placement_steps": [0, 10]},
            {"placement_steps": [0]}]
    share, low, high = early_share(rows)
    assert share == pytest.approx(3 / 4) and 0.0 <= low <= share <= high <= 1.0
    assert np.isnan(early_share([{"placement_steps": [0]}])[0])


def test_results_from_before_a_setting_existed_still_load_and_resume(tmp_path):
    """A file written before a setting of ADDED_SETTINGS existed (no column for it): its rows
    keep their keys (the default stays out of the key), read as the default, and take new
    default-setting rows; a run with the new setting changed cannot go into that file."""
    from dataclasses import asdict, replace

    from lightplace_ros.core.evaluation import ReferencePoints
    from lightplace_ros.core.mission import MissionResult, MissionSettings
    from lightplace_ros.experiments.results import result_row

    refs = ReferencePoints(all_off=3.0, floor=0.5, oracle=1.0, unknown_above_desired=0.1)
    settings = MissionSettings(level="A", steps=1)
    done = MissionResult(settings=asdict(settings), final_rmse=1.0, rmse_per_step=[1.0],
                         placement_steps=[0], path=[0, 1], final_configuration={},
                         log_likelihood_per_step=[0.0], placement_objectives=[0.0],
                         wall_seconds=1.0, component_seconds={"placement": 0.5})
    written = tmp_path / "new.csv"
    ResultsFile(written).append(result_row(replace(done, settings=asdict(replace(settings, seed=1))), refs))
    with open(written, newline="") as src:
        table = list(csv.reader(src))
    drop = table[0].index("fixed_brightness")
    old = tmp_path / "runs.csv"
    with open(old, "w", newline="") as dst:
        csv.writer(dst).writerows([row[:drop] + row[drop + 1:] for row in table])
    assert "fixed_brightness" not in old.read_text().splitlines()[0]
    (key, row), = ResultsFile(old).load().items()
    assert row["settings"].fixed_brightness == 0.0 and run_key(row["settings"]) == key
    assert "fixed_brightness" not in key
    assert "fixed_brightness=1.0" in run_key(replace(row["settings"], fixed_brightness=1.0))

    ResultsFile(old).append(result_row(done, refs))
    assert set(ResultsFile(old).load()) == {key, run_key(settings)}
    fixed = replace(settings, fixed_brightness=1.0)
    done.settings = asdict(fixed)
    with pytest.raises(ValueError, match="no column for fixed_brightness"):
        ResultsFile(old).append(result_row(done, refs))
