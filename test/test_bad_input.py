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
