"""Bad command lines, damaged and foreign files, a broken ROS environment: each fails at once
with one line ``lightplace <command>: ...`` naming the bad value, the right exit code, no
traceback, nothing left running and no folder left behind (issue 29).

The table runs in processes forked from one that has imported the CLI already
(``test/fork_runner.py``), so a case costs a fork, not ~1 s of imports; the signal cases and a
few real-process cases follow the table.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bad_input_cases import BINARY, CASES, FIFO, RUNTIME, USAGE, write_inputs

pytestmark = pytest.mark.timeout(600)

RUNNER = Path(__file__).with_name("fork_runner.py")
#: a bad input fails within this many seconds (most take a tenth of that)
FAIL_WITHIN_S = 5.0


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return write_inputs(tmp_path_factory.mktemp("bad_inputs"))


@pytest.fixture(scope="module")
def outcomes(folder, tmp_path_factory) -> dict[str, dict]:
    """Every case run once through the fork runner (several at a time)."""
    cases_dir = tmp_path_factory.mktemp("cases")
    cases = []
    for c in CASES:
        cwd = cases_dir / c.name
        cwd.mkdir()
        cases.append({"name": c.name, "argv": [a.replace("{folder}", str(folder)) for a in c.argv],
                      "env": {k: v.replace("{folder}", str(folder)) for k, v in c.env.items()},
                      "unset": list(c.unset), "cwd": str(cwd), "timeout": 30.0})
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(RUNNER)], input=json.dumps(cases), text=True,
                          capture_output=True, env=env, timeout=540,
                          cwd=Path(__file__).parent)
    assert proc.returncode == 0, proc.stderr
    return {o["name"]: o for o in json.loads(proc.stdout)}


def test_the_table_has_300_cases_across_every_subcommand():
    from lightplace_ros.cli import SUBCOMMANDS
    assert len(CASES) >= 300 and len({c.name for c in CASES}) == len(CASES)
    assert set(SUBCOMMANDS) <= {c.argv[0] for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_fails_at_once_with_one_line(outcomes, folder, case):
    o = outcomes[case.name]
    assert o["code"] is not None, f"still running after 30 s: {o['stderr'][-500:]}"
    text = o["stderr"] + o["stdout"]
    assert "Traceback" not in text and "internal error" not in text, text[-2000:]
    assert o["code"] == case.code, o["stderr"]
    lines = o["stderr"].splitlines()
    assert lines, "no error line"
    assert lines[-1].startswith(f"lightplace {case.argv[0]}: "), lines
    named = case.names.replace("{folder}", str(folder))
    assert named in lines[-1], (named, lines[-1])
    assert len(lines) == 1 or case.status_lines, o["stderr"]
    assert o["seconds"] < FAIL_WITHIN_S, o["seconds"]
    assert not o["left_processes"], "a process of the case was still running"
    assert not o["left_files"], f"left in the temporary folder: {o['left_files']}"
    if case.code == USAGE:
        assert o["stdout"] == "", "a usage error stops before any work"


def test_inputs_exist(folder):
    assert (folder / BINARY).is_file() and (folder / FIFO).is_fifo()
    assert RUNTIME != USAGE


def run_lightplace(argv, timeout=240, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).parent / "lightplace"), *argv],
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, **kwargs)


def test_values_reach_the_nodes_typed(tmp_path):
    """A run folder and a bag whose names hold `` #`` keep their names (not cut at the YAML
    comment), and a brightness written ``1e-05`` reaches the nodes as a number."""
    run_dir, bag = tmp_path / "run #1", tmp_path / "bag #1.mcap"
    proc = run_lightplace(["graph", "--steps", "2", "--json", "--run-dir", str(run_dir),
                           "--record", str(bag), "--fixed-brightness", "0.00001"])
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["settings"]["fixed_brightness"] == 1e-05
    assert (run_dir / "result.json").is_file() and bag.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag #1.mcap", "run #1"]


@pytest.mark.parametrize("value", ["run #1", "1e-05", "true", "~", "a: b", "[1]", "'q'", 'say "x"',
                                   1e-05, 2.0, -0.0, 10**12, True, [1.5, 2.0], ["a #", "b"]])
def test_a_parameter_value_reads_back_as_itself(value):
    """What ``-p name:=<text>`` hands over reads back, as YAML 1.1 (rcl's libyaml), as the
    same type and value."""
    import yaml

    from lightplace_ros.launcher import _param_text
    back = yaml.safe_load(_param_text(value))
    assert back == value and type(back) is type(value)


def test_undefined_metrics_are_null_with_a_reason(tmp_path):
    """On a level where no placement beats all lights off (oracle = all off) the mission still
    prints its result: gap closed null, with the reason."""
    level = tmp_path / "all_off.yaml"
    level.write_text("n_obstacles: 0\nn_unknown_lights: 60\nn_target_lights: 1\n"
                     "n_configured_lights: 1\nunknown_brightness: 1.0\ngrid: [5, 5]\n")
    proc = run_lightplace(["mission", "--level", str(level), "--steps", "2", "--json"])
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["references"]["oracle"] == result["references"]["all_off"]
    assert result["metrics"]["gap_closed"] is None
    assert "no gap to close" in result["metrics"]["undefined"]["gap_closed"]
    text = run_lightplace(["mission", "--level", str(level), "--steps", "2"])
    assert text.returncode == 0 and "gap closed undefined" in text.stdout


def test_regret_against_a_perfect_oracle_is_null():
    from lightplace_ros.core.evaluation import ReferencePoints, run_metrics
    refs = ReferencePoints(all_off=4.0, floor=0.0, oracle=0.0, unknown_above_desired=0.0)
    metrics = run_metrics([3.0, 1.0], [0], refs)
    assert metrics["gap_closed"] == pytest.approx(0.75) and metrics["regret"] is None
    assert set(metrics["undefined"]) == {"regret", "mean_regret"}


@pytest.mark.parametrize("system, trigger, param", [
    ("baseline", "logprob", 1.07), ("proposed", "every", 10), ("baseline", "every", 10),
    ("proposed", "logprob", 1.07)])
def test_a_trigger_chosen_alone_takes_its_own_default_parameter(system, trigger, param):
    """``--system baseline --trigger logprob`` is Logprob 1.07, not Logprob with the Every-10
    period; ``--trigger every`` alone is Every 10, not refused for a period of 1.07."""
    from lightplace_ros.core.settings import MissionSettings
    settings = MissionSettings.for_system(system, trigger=trigger)
    settings.validate()
    assert settings.trigger_param == param
    assert MissionSettings.for_system(system, trigger=trigger, trigger_param=3.0).trigger_param == 3.0
