"""The rehearsed field study (``lightplace field-study``, experiments/field_study.py): the
paper's field claims on synthetic results (claims that hold and claims that fail), the resume
bookkeeping on synthetic run folders, and the quick study end to end (slow)."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from lightplace_ros.experiments import field_study as fs

QUICK = fs.StudySettings(steps=3, time_scale=5.0, survey_budget=4)


def _row(room, system, seed, rmse, median, upper, top):
    return {"room": room, "system": system, "seed": seed, "rmse": rmse,
            "median_abs_error": median, "upper_quartile_abs_error": upper, "max_abs_error": top}


def _rows(no_unknown, two_unknown, seeds=2):
    """Synthetic results: ``*_unknown`` = {system: (rmse, median, upper quartile, max)} and a
    seed adds 0.1 to every number (both systems alike: the pairs keep their difference)."""
    return [_row(room, system, seed, *(v + 0.1 * seed for v in values))
            for seed in range(seeds) for room, table in (("field-no-unknown", no_unknown),
                                                         ("field", two_unknown))
            for system, values in table.items()]


def _verdicts(rows):
    return [c.verdict for c in fs.field_claims(rows)]


def test_the_papers_field_claims_hold_when_the_results_say_so():
    rows = _rows({"proposed": (2.0, 1.5, 2.5, 5.0), "baseline": (3.0, 2.0, 3.5, 8.0)},
                 {"proposed": (3.0, 2.0, 3.0, 6.0), "baseline": (3.5, 2.1, 4.0, 9.0)})
    claims = fs.field_claims(rows)
    assert [c.verdict for c in claims] == ["holds"] * 4
    assert [c.room for c in claims] == ["field-no-unknown", "field", "field", "field"]
    # (ii)'s median: 100 (2.15 - 2.05) / 2.15 = 4.7 % over the two seeds' medians, within 10 %
    assert "+4.7 %" in claims[3].finding and "over 2 seed(s)" in claims[3].finding
    assert "difference -1.00 [-1.00, -1.00]" in claims[0].finding      # RMSE 2 vs 3 per seed


def test_the_papers_field_claims_fail_when_the_results_say_otherwise():
    # (i): proposed worse; (ii): upper quartile equal, max lower, median far better (not
    # comparable: 40 % lower is no "comparable" median)
    rows = _rows({"proposed": (3.2, 1.5, 2.5, 5.0), "baseline": (3.0, 2.0, 3.5, 8.0)},
                 {"proposed": (3.0, 1.2, 4.0, 6.0), "baseline": (3.5, 2.0, 4.0, 9.0)})
    assert _verdicts(rows) == ["fails", "fails", "holds", "fails"]
    # one seed better, one worse: the interval straddles zero, the claim fails
    mixed = [_row("field-no-unknown", "proposed", 0, 2.0, 1, 1, 1),
             _row("field-no-unknown", "baseline", 0, 3.0, 1, 1, 1),
             _row("field-no-unknown", "proposed", 1, 3.0, 1, 1, 1),
             _row("field-no-unknown", "baseline", 1, 2.5, 1, 1, 1)]
    c = fs.field_claims(mixed)
    assert c[0].verdict == "fails" and [x.verdict for x in c[1:]] == ["no data"] * 3
    # a seed with one system only is no pair
    assert fs.compare_room(mixed[:3], "field-no-unknown", "rmse").pairs == 1


def test_the_summary_states_each_claim_and_the_comparisons(tmp_path):
    rows = _rows({"proposed": (2.0, 1.5, 2.5, 5.0), "baseline": (3.0, 2.0, 3.5, 8.0)},
                 {"proposed": (3.0, 2.0, 3.0, 6.0), "baseline": (3.5, 2.1, 4.0, 9.0)})
    for r in rows:
        r.update(simulated_true_rmse=None, cells_measured=158, cells_unreached=0,
                 cells_skipped=0, replacements=2, wall_seconds=60.0, folder="x")
    text = fs.summary_markdown(QUICK, 2, rows, None, tmp_path)
    assert "8 of 8 runs finished" in text and "## Paper field claims" in text
    assert text.count("| holds |") == 4 and "within +-10 %" in text
    assert "| field | upper quartile | 3.05 | 4.05 | -1.00 [-1.00, -1.00] |" in text


def _folder(spec, name, result=False):
    folder = spec.runs_dir / name
    folder.mkdir(parents=True)
    (folder / "params.yaml").write_text("{}\n")
    (folder / "run.yaml").write_text("{}\n")
    if result:
        (folder / "field_result.json").write_text("{}\n")
    return folder


def test_resume_bookkeeping_new_stopped_finished(tmp_path):
    specs = fs.study_runs(QUICK, 2, tmp_path)
    assert len(specs) == 8 and len({s.key for s in specs}) == 8
    assert [(s.room, s.system, s.seed) for s in specs[:4]] == [
        ("field-no-unknown", "proposed", 0), ("field-no-unknown", "baseline", 0),
        ("field", "proposed", 0), ("field", "baseline", 0)]
    spec = specs[0]
    assert fs.run_state(spec) == ("new", None)
    new = fs.rehearse_command(spec, "new", None, 17)
    assert new[new.index("--level") + 1] == "field-no-unknown"
    assert new[new.index("--system") + 1] == "proposed" and new[new.index("--seed") + 1] == "0"
    assert new[new.index("--survey-budget") + 1] == "4" and "--resume" not in new
    assert new[new.index("--domain-id") + 1] == "17" and "LOCALHOST" in new
    (spec.runs_dir / "rehearsal_2026-01-01_00-00-00").mkdir(parents=True)   # no params: unmade
    assert fs.run_state(spec) == ("new", None)
    first = _folder(spec, "rehearsal_2026-01-01_00-00-01")
    stopped = _folder(spec, "rehearsal_2026-01-01_00-00-02")
    assert fs.run_state(spec) == ("stopped", stopped)                   # the newest one
    again = fs.rehearse_command(spec, "stopped", stopped, 17)
    assert again[again.index("--resume") + 1] == str(stopped) and "--steps" not in again
    (first / "field_result.json").write_text("{}\n")
    assert fs.run_state(spec) == ("finished", first)

    class Engine:               # what run_study hands an engine: only the unfinished runs
        def run(self, todo, finished, log):
            self.todo = list(todo)
            for s in todo:
                finished(s, error="stopped") if s.seed else finished(s, {"key": s.key})

    class Bar:
        n = 0

        def update(self, k=1):
            Bar.n += k
    engine = Engine()
    report = fs.run_study(specs, engine, Bar(), log=lambda m: None)
    assert engine.todo == specs[1:] and report.skipped == 1 and Bar.n == 7
    assert report.executed == 3 and [k for k, _ in report.failures] == [s.key for s in specs[4:]]


def test_a_study_folder_keeps_its_settings(tmp_path):
    assert fs.settled_settings(tmp_path, QUICK, explicit=True) == QUICK      # nothing saved
    fs.save_settings(tmp_path, QUICK, 1)
    assert fs.saved_seeds(tmp_path) == 1
    assert fs.settled_settings(tmp_path, fs.StudySettings(), explicit=False) == QUICK
    assert fs.settled_settings(tmp_path, QUICK, explicit=True) == QUICK
    with pytest.raises(fs.StudyError, match="other settings"):
        fs.settled_settings(tmp_path, fs.StudySettings(steps=70), explicit=True)


@pytest.mark.slow(reason="four rehearsals of the field rooms (3 steps, 4 survey cells each): "
                         "minutes")
@pytest.mark.timeout(3600)    # a rehearsal took 6-8 min at a load of 30-50 on 2 CPUs
def test_the_quick_study_runs_end_to_end_and_resumes(tmp_path, ros_isolation):
    out = tmp_path / "study"
    command = [sys.executable, "-m", "lightplace_ros.cli", "field-study", "--out", str(out),
               "--quick", "--no-progress"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=3300)
    assert done.returncode == 0, done.stderr[-3000:]
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["room"], r["system"]) for r in rows) == sorted(
        (room, system) for room in fs.ROOMS for system in fs.SYSTEMS)
    for r in rows:
        result = json.loads(Path(r["folder"], "field_result.json").read_text())
        assert Path(r["folder"]).parent.parent == out / "runs"
        assert int(r["cells_measured"]) + len(result["unreached"]) == 4      # the budget
        assert int(r["cells_skipped"]) == len(result["skipped"]) > 100
        assert result["settings"]["steps"] == 3
    summary = (out / "summary.md").read_text()
    assert "## Paper field claims" in summary and "4 of 4 runs finished" in summary
    assert (out / "seed_0" / "field_report.png").is_file()
    assert "ran 4, skipped 0" in done.stderr
    # a re-run keeps every finished run; --report-only redraws without running
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "ran 0, skipped 4" in again.stderr, again.stderr[-2000:]
    report = subprocess.run([*command[:6], "--report-only"], capture_output=True, text=True,
                            timeout=600)      # the folder's own settings (no --quick)
    assert report.returncode == 0, report.stderr[-2000:]
    assert (out / "summary.md").read_text() == summary
