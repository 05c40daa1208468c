"""``lightplace experiment --engine ray`` against a real Ray head on 127.0.0.1 (2 CPUs, started
by the fixture and stopped afterwards, also when a test fails): the same rows as the local
engine, a killed worker's run retried and written once, a killed sweep resumed, a raising run
reported while the sweep goes on, Ctrl-C stopping the outstanding tasks. Plus: the base install
has no Ray, the ``ray`` extra has it. Small panels of short missions keep this under ~2 minutes.
"""
from __future__ import annotations

import csv
import importlib.metadata
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from lightplace_ros.cli import main
from lightplace_ros.experiments.results import ResultsFile

#: how long a wait may take before the test fails: a guard against a hang, not a timing (a mission
#: sweep on a 2-core machine shared with other work can take minutes)
GUARD_SECONDS = 300
pytestmark = pytest.mark.timeout(2 * GUARD_SECONDS)

ROOT = Path(__file__).resolve().parents[1]
#: columns that say when, how long and where a run ran; every other column is the mission's
VOLATILE = ("wall_seconds", "placement_seconds", "component_seconds", "finished_at", "host", "pid")
TASK_TITLE = b"ray::_mission_task"   # a Ray worker's process title while it runs a mission
#: no usage reports to Ray's servers from the test cluster or its drivers; no token
#: authentication (else a token file left in ~/.ray by an earlier local Ray instance turns it on
#: for the head, and drivers given an address would need RAY_AUTH_MODE=token)
RAY_ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}


def data_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def wait_for(condition, what: str, alive=None):
    """Poll ``condition()`` until it returns something truthy; fail after ``GUARD_SECONDS`` or
    when the process ``alive`` ended first."""
    deadline = time.monotonic() + GUARD_SECONDS
    while time.monotonic() < deadline:
        got = condition()
        if got:
            return got
        if alive is not None and alive.poll() is not None:
            pytest.fail(f"process ended (exit {alive.returncode}) before {what}: "
                        f"{alive.stderr.read() if alive.stderr else ''}")
        time.sleep(0.02)
    pytest.fail(f"timed out waiting for {what}")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head():
    """A Ray head on 127.0.0.1 (``ray start --head --block`` in a session of its own):
    (address, session id).

    Stopped with SIGTERM (Ray drains and stops its processes), then whatever is left in its
    session is killed: nothing of it outlives the module, whatever the tests did."""
    pytest.importorskip("ray", reason="needs the optional Ray extra (scripts/bootstrap.sh ray; "
                        "scripts/test.sh installs it)")
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")   # short: Ray's socket paths must fit
    port = free_port()
    log_path = Path(temp) / "head.log"
    cmd = [str(Path(sys.executable).with_name("ray")), "start", "--head", "--block",
           "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "2",
           "--include-dashboard=false", "--disable-usage-stats", "--temp-dir", temp,
           "--object-store-memory", str(100 * 2 ** 20)]
    with open(log_path, "w") as log:
        head = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=RAY_ENV,
                                start_new_session=True)
    try:
        wait_for(lambda: "Ray runtime started" in log_path.read_text(), "the Ray head", alive=head)
        yield f"127.0.0.1:{port}", head.pid
    finally:
        head.terminate()
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            pass
        for pid in session_pids(head.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        head.wait()
        shutil.rmtree(temp, ignore_errors=True)


def experiment_cmd(*args, out: Path) -> list[str]:
    return [sys.executable, "-m", "lightplace_ros.cli", "experiment", *args, "--out", str(out),
            "--no-progress"]


def sweep_cmd(address: str, out: Path, seeds: int, steps: int) -> list[str]:
    """A model-study sweep on the cluster: 2 arms x ``seeds`` missions of ``steps`` steps (in the
    default regime)."""
    return experiment_cmd("model", "--envs", "1", "--seeds", str(seeds), "--steps", str(steps),
                          "--regime", "default", "--engine", "ray", "--address", address, out=out)


def start(cmd: list[str]) -> subprocess.Popen:
    """``cmd`` in the background, in a session of its own (so a kill reaches only it; Ctrl-C's
    action is the default even in a background test run: test/conftest.py)."""
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=RAY_ENV, start_new_session=True)


def session_pids(sid: int) -> list[int]:
    """Pids of the processes of session ``sid`` (the head's: Ray gives its workers their own
    process groups, but they stay in the session)."""
    pids = []
    for entry in os.listdir("/proc"):
        try:
            if entry.isdigit() and os.getsid(int(entry)) == sid:
                pids.append(int(entry))
        except ProcessLookupError:
            continue
    return pids


def running_missions(sid: int) -> list[int]:
    """Pids of the head's Ray workers that are running a mission now."""
    pids = []
    for pid in session_pids(sid):
        try:
            if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(TASK_TITLE):
                pids.append(pid)
        except (FileNotFoundError, ProcessLookupError):
            continue
    return pids


def kill_a_running_mission(sid: int, sweep: subprocess.Popen) -> int:
    """SIGKILL a worker in the middle of a mission: stopped first, so that it cannot finish the
    mission between the look at its title and the kill. Returns its pid."""
    while True:
        pid = wait_for(lambda: running_missions(sid), "a running mission", alive=sweep)[0]
        os.kill(pid, signal.SIGSTOP)
        if pid in running_missions(sid):
            os.kill(pid, signal.SIGKILL)
            return pid
        os.kill(pid, signal.SIGCONT)   # it had just finished its mission: take another


def test_ray_engine_rows_equal_the_local_engines(ray_head, tmp_path):
    address, _ = ray_head
    args = ["model", "--quick", "--steps", "3", "--regime", "default"]
    # the local engine in this process (its serial path: the same run_one as its pool)
    assert main(["experiment", *args, "--out", str(tmp_path / "local"), "--workers", "1",
                 "--no-progress"]) == 0
    done = subprocess.run(experiment_cmd(*args, "--engine", "ray", "--address", address,
                                         out=tmp_path / "ray"),
                          capture_output=True, text=True, env=RAY_ENV, timeout=GUARD_SECONDS)
    assert done.returncode == 0, done.stderr
    assert f"Ray cluster at {address}: 2 CPUs on 1 node(s)" in done.stderr
    local = {r["key"]: r for r in data_rows(tmp_path / "local" / "runs.csv")}
    remote = {r["key"]: r for r in data_rows(tmp_path / "ray" / "runs.csv")}
    assert len(local) == 2 and local.keys() == remote.keys()
    for key, row in local.items():
        assert {k: v for k, v in remote[key].items() if k not in VOLATILE} == \
            {k: v for k, v in row.items() if k not in VOLATILE}
    assert (tmp_path / "ray" / "summary.md").read_text().count("2 of 2 runs finished") == 1


def test_a_killed_workers_run_is_retried_and_written_once(ray_head, tmp_path):
    address, sid = ray_head
    out = tmp_path / "exp"
    sweep = start(sweep_cmd(address, out, seeds=2, steps=3))
    try:
        victim = str(kill_a_running_mission(sid, sweep))
        finished_before = {r["key"] for r in data_rows(out / "runs.csv")}
        _, stderr = sweep.communicate(timeout=GUARD_SECONDS)
    finally:
        sweep.kill()
    assert sweep.returncode == 0, stderr
    assert "ran 4, skipped 0 already finished, 0 failed" in stderr
    rows = data_rows(out / "runs.csv")
    assert len(rows) == 4 == len({r["key"] for r in rows})
    # the mission it was running is in the CSV once, finished by another worker: retried
    assert len(finished_before) < 4
    assert {r["key"] for r in rows if r["pid"] == victim} <= finished_before


def test_a_killed_sweep_rerun_skips_the_finished_runs(ray_head, tmp_path):
    address, _ = ray_head
    out = tmp_path / "exp"
    cmd = sweep_cmd(address, out, seeds=3, steps=3)
    sweep = start(cmd)
    try:
        wait_for(lambda: len(data_rows(out / "runs.csv")) >= 2, "two finished runs", alive=sweep)
    finally:
        os.killpg(sweep.pid, signal.SIGKILL)
        sweep.wait()
    before = data_rows(out / "runs.csv")
    assert 2 <= len(before) < 6, "finished before it could be killed"
    done = subprocess.run(cmd, capture_output=True, text=True, env=RAY_ENV, timeout=GUARD_SECONDS)
    assert done.returncode == 0, done.stderr
    after = data_rows(out / "runs.csv")
    assert after[: len(before)] == before
    assert len(after) == 6 == len({r["key"] for r in after})
    assert f"ran {6 - len(before)}, skipped {len(before)}" in done.stderr


def test_a_raising_run_is_reported_failed_and_the_sweep_goes_on(ray_head, tmp_path):
    address, _ = ray_head
    script = """
import sys
from dataclasses import replace
from lightplace_ros.experiments.ray_engine import RayEngine
from lightplace_ros.experiments.results import ResultsFile
from lightplace_ros.experiments.runner import run_missions
from lightplace_ros.experiments.studies import Panel, all_runs, study_arms
runs = all_runs(study_arms(["model"], ["default"]), Panel(envs=1, seeds=1, steps=3))
broken = replace(runs[0], planner="no-such-planner")
report = run_missions([broken] + runs, ResultsFile(sys.argv[1]), engine=RayEngine(sys.argv[2]),
                      progress=False, log=lambda msg: None)
print(report.executed, len(report.failures))
print(report.failures[0][1])
"""
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "runs.csv"), address],
                          capture_output=True, text=True, env=RAY_ENV, timeout=GUARD_SECONDS)
    assert done.returncode == 0, done.stderr
    counts, error = done.stdout.split("\n", 1)
    assert counts == "2 1"
    assert "planner must be one of" in error and "no-such-planner" in error
    rows = ResultsFile(tmp_path / "runs.csv").load()
    assert len(rows) == 2 and all(r["settings"].planner == "pomcpow" for r in rows.values())


def test_ctrl_c_stops_the_outstanding_tasks_and_keeps_the_csv_consistent(ray_head, tmp_path):
    address, sid = ray_head
    out = tmp_path / "exp"
    sweep = start(sweep_cmd(address, out, seeds=3, steps=3))
    try:
        wait_for(lambda: running_missions(sid), "a running mission", alive=sweep)
        os.killpg(sweep.pid, signal.SIGINT)   # what Ctrl-C in its terminal sends
        _, stderr = sweep.communicate(timeout=GUARD_SECONDS)
    finally:
        sweep.kill()
    assert sweep.returncode == 130, stderr
    assert "finished runs are in the CSV, re-run to resume" in stderr
    wait_for(lambda: not running_missions(sid), "the cancelled missions to stop")
    lines = (out / "runs.csv").read_text().splitlines() if (out / "runs.csv").exists() else []
    assert len(ResultsFile(out / "runs.csv").load()) == max(len(lines) - 1, 0) < 6


def test_an_address_nobody_answers_on_is_one_line(tmp_path, capsys):
    pytest.importorskip("ray")
    address = f"127.0.0.1:{free_port()}"   # closed again: nothing listens there
    argv = ["experiment", "model", "--quick", "--engine", "ray", "--address", address,
            "--out", str(tmp_path), "--no-progress"]
    assert main(argv) == 1
    assert capsys.readouterr().err.splitlines()[-1].startswith(
        f"lightplace experiment: cannot reach the Ray cluster at {address}: ")
    assert main(argv[:-4] + ["localhost", "--out", str(tmp_path)]) == 2
    assert "--address must be HOST:PORT" in capsys.readouterr().err


def _requirement_names(path: Path) -> set[str]:
    """Package names a requirements file installs, following its ``-r`` includes."""
    names = set()
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith("-r"):
            names |= _requirement_names(path.parent / line[2:].strip())
        elif line:
            names.add(re.split(r"[=<>!~\[; ]", line, maxsplit=1)[0].lower())
    return names


def test_the_base_install_has_no_ray_and_the_extra_pins_it():
    assert "ray" not in _requirement_names(ROOT / "requirements" / "all.txt")   # bootstrap's
    pinned = [line for line in (ROOT / "requirements" / "ray.txt").read_text().splitlines()
              if line and not line.startswith("#")]
    assert len(pinned) == 1 and re.fullmatch(r"ray==[\d.]+", pinned[0])
    requires = importlib.metadata.requires("lightplace_ros") or []
    assert requires == [f'{pinned[0]}; extra == "ray"']   # nothing unconditional; ray as extra
