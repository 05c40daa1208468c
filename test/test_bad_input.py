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
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from bad_input_cases import BINARY, CASES, FIFO, RUNTIME, USAGE, write_inputs
from fork_runner import run_in_forks

pytestmark = pytest.mark.timeout(600)

#: a bad input fails within this much CPU time of its own (most take a tenth of that): the
#: time to fail, measured so that a machine loaded by other work does not fail the test (no
#: wall-time bound: a case still running after its 30 s timeout fails as not ended)
FAIL_WITHIN_CPU_S = 5.0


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
    return run_in_forks(cases)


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
    assert o["cpu_seconds"] < FAIL_WITHIN_CPU_S, o["cpu_seconds"]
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


@pytest.mark.graph       # lightplace graph in a subprocess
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
    level.write_text("n_obstacles: 0\nn_unknown_lights: 25\nn_target_lights: 1\n"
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


@pytest.mark.parametrize("written, code, ends", [(True, 0, "finished"), (False, 0, "fails"),
                                                 (True, 1, "fails")])
def test_the_finisher_ends_the_launch_only_with_its_result(tmp_path, written, code, ends):
    """sim.launch.py's run rules: the monitor's exit 0 ends the launch as finished only when
    its result file exists (stopped by SIGTERM before it wrote it, it is a failure)."""
    pytest.importorskip("launch.actions", reason="needs the launch package of a full ROS install")
    from types import SimpleNamespace

    from launch import LaunchContext
    from launch.actions import EmitEvent, OpaqueFunction

    from lightplace_ros.launch_rules import NodeExited, _on_exit
    result = tmp_path / "result.json"
    if written:
        result.write_text("{}")
    event = SimpleNamespace(returncode=code, process_name="mission_monitor-6")
    context = LaunchContext()
    actions = _on_exit(event, context, True, str(result))
    if ends == "finished":
        assert isinstance(actions[0], EmitEvent)
        return
    assert isinstance(actions[0], OpaqueFunction)
    with pytest.raises(NodeExited, match="without writing" if code == 0 else "with code 1"):
        actions[0].execute(context)


def test_a_stopped_monitor_fails_and_a_misspelt_parameter_is_warned_about(ros_isolation):
    """The mission monitor stopped (SIGTERM) before it wrote its result exits 1, not 0, and
    removed an earlier run's result at start; a node warns once about a parameter it does not
    declare (here a misspelt one), not about the graph's ``/**`` parameters."""
    import signal

    from lightplace_ros.launcher import Launcher, NodeSpec
    result = ros_isolation.run_dir / "result.json"
    ros_isolation.run_dir.mkdir(parents=True, exist_ok=True)
    result.write_text("{\"stale\": true}")
    params = ros_isolation.run_dir / "params.yaml"
    params.write_text("/**:\n  ros__parameters: {not_mine: 1}\n"
                      "mission_monitor:\n  ros__parameters: {stepz: 3}\n")
    spec = NodeSpec(name="mission_monitor", module="lightplace_ros.nodes.mission_monitor_node",
                    params_file=str(params),
                    parameters={"steps": 2, "result_file": str(result), "levle": "A"})
    with Launcher([spec], domain_id=ros_isolation.domain_id,
                  run_dir=ros_isolation.run_dir) as run:
        run.wait_for(lambda: "does not have" in run.stderr("mission_monitor"), timeout=60)
        assert not result.exists()
        run.signal("mission_monitor", signal.SIGTERM)
        run.wait_for(lambda: not run.running()["mission_monitor"], timeout=30)
    assert run.result.returncodes["mission_monitor"] == 1
    err = run.stderr("mission_monitor")
    assert "levle, stepz (misspelt?)" in err and "not_mine" not in err
    assert err.count("does not have") == 1 and "no result written" in err


def _started(argv: list[str], wait_for: str, timeout: float = 60.0,
             **popen) -> tuple[subprocess.Popen, str]:
    """``lightplace argv`` started (``popen``: more Popen arguments), once ``wait_for`` is on its
    stderr; what it printed."""
    import select
    proc = subprocess.Popen([str(Path(sys.executable).parent / "lightplace"), *argv],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen)
    shown = b""
    deadline = time.monotonic() + timeout
    while wait_for.encode() not in shown or not shown.endswith(b"\n"):
        ready, _, _ = select.select([proc.stderr], [], [], max(0.0, deadline - time.monotonic()))
        chunk = os.read(proc.stderr.fileno(), 4096) if ready else b""
        if not chunk:
            proc.kill()
            raise AssertionError(f"{wait_for!r} not shown: {shown!r}")
        shown += chunk
    return proc, shown.decode()


def _child_running(parent: int, module: str, timeout: float = 60.0) -> int:
    """The pid of ``parent``'s child process running ``module``, once it exists."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in Path(f"/proc/{parent}/task/{parent}/children").read_text().split():
            try:
                if module.encode() in Path(f"/proc/{child}/cmdline").read_bytes():
                    return int(child)
            except OSError:
                continue
        time.sleep(0.02)
    raise AssertionError(f"no process of {module} within {timeout:g} s")


def _proc_status(pid: int) -> dict[str, str]:
    lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    return dict(line.split(":\t", 1) for line in lines if ":\t" in line)


def _signal_pending(pid: int, signum: int) -> bool:
    status = _proc_status(pid)
    return any(int(status[key], 16) >> (signum - 1) & 1 for key in ("SigPnd", "ShdPnd"))


def test_ctrl_c_on_smoke_before_its_check_is_no_success():
    """The check (the listener's exit 0 after its goal's result) is held: the listener is
    stopped (SIGSTOP) before the Ctrl-C, so the Ctrl-C comes before the check can have ended;
    it goes on once the smoke command has passed the stop on to it (its SIGINT pending)."""
    proc, _ = _started(["smoke"], "nodes, ROS_DOMAIN_ID")
    listener = _child_running(proc.pid, "lightplace_ros.nodes.smoke_listener")
    os.kill(listener, signal.SIGSTOP)
    try:
        deadline = time.monotonic() + 10
        while (state := _proc_status(listener)["State"][0]) not in "TtZX" \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        assert state in "Tt", f"the listener ended (or ran on) before its stop: {state}"
        proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 60
        while proc.poll() is None and not _signal_pending(listener, signal.SIGINT) \
                and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        try:
            os.kill(listener, signal.SIGCONT)
        except ProcessLookupError:
            pass
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "worked" not in out and err.strip().splitlines()[-1] == "lightplace smoke: interrupted"


@pytest.mark.graph
def test_sighup_to_graph_removes_its_run_folder():
    proc, shown = _started(["graph", "--steps", "50", "--figure", "", "-v"], "measured step 1 ")
    run_dir = Path(re.search(r"run folder (\S+)", shown).group(1))
    assert run_dir.is_dir()
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 129, err
    assert err.strip().splitlines()[-1] == "lightplace graph: hung up" and "Traceback" not in err
    assert not run_dir.exists()
    nodes = subprocess.run(["pgrep", "-f", f"result_file:={run_dir}"], capture_output=True)
    assert nodes.returncode == 1, "no node of the run is left"


def _session_pids(sid: int) -> list[int]:
    pids = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            if os.getsid(int(entry)) == sid:
                pids.append(int(entry))
        except ProcessLookupError:
            continue
    return pids


@pytest.mark.graph       # a local Ray instance
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_to_a_ray_sweep_is_one_exit_line_and_leaves_nothing(tmp_path, signum):
    """SIGTERM (SIGHUP) to ``experiment --engine ray`` once its local Ray instance runs: exit
    143 (129) with the boundary's line, not Ray's C++ stack dump and abort (134); no process
    of its session (Ray's head and workers) and no Ray session folder left behind."""
    pytest.importorskip("ray", reason="needs the optional Ray extra (scripts/bootstrap.sh ray)")
    tmp = Path(tempfile.mkdtemp(prefix="lpr", dir="/tmp"))   # short: Ray's socket paths must fit
    env = {**os.environ, "TMPDIR": str(tmp), "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_AUTH_MODE": "disabled"}
    env.pop("RAY_TMPDIR", None)
    proc = None
    try:
        proc, _ = _started(["experiment", "model", "--envs", "1", "--seeds", "2", "--steps", "3",
                            "--regime", "default", "--engine", "ray", "--workers", "1",
                            "--out", str(tmp_path / "exp"), "--no-progress"],
                           "CPUs on 1 node(s)", timeout=120, env=env, start_new_session=True)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        left = _session_pids(proc.pid)
        assert proc.returncode == 128 + signum, err
        assert "Traceback" not in err and "received at time" not in err, err
        word = "terminated" if signum == signal.SIGTERM else "hung up"
        assert err.strip().splitlines()[-1] == f"lightplace experiment: {word}"
        assert not left, "a process of the Ray instance is left"
        assert list(tmp.iterdir()) == [], "Ray's session folder is left"
    finally:
        for pid in _session_pids(proc.pid) if proc else []:
            os.kill(pid, signal.SIGKILL)
        shutil.rmtree(tmp, ignore_errors=True)


def _sample_with_garbage(path: Path, topic: str) -> int:
    """The sample bag with the payload of the first message on ``topic`` replaced by a CDR
    header and 3 bytes of garbage; that message's number in the bag (file order)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    from bad_input_cases import SAMPLE_BAG
    damaged = None
    with open(SAMPLE_BAG, "rb") as src, open(path, "wb") as out:
        reader, writer = make_reader(src), Writer(out)
        writer.start(profile="ros2", library="test")
        summary = reader.get_summary()
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in summary.schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids[c.schema_id], c.metadata)
                       for cid, c in summary.channels.items()}
        for index, (_, channel, message) in enumerate(reader.iter_messages(log_time_order=False), 1):
            data = message.data
            if damaged is None and channel.topic == topic:
                damaged, data = index, b"\x00\x01\x00\x00gar"
            writer.add_message(channel_ids[channel.id], log_time=message.log_time, data=data,
                               publish_time=message.publish_time)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        writer.finish()
    return damaged


@pytest.mark.parametrize("argv", [["replay", "--fast"], ["replay", "--topics", "/measurement"],
                                  ["replay", "--rebuild-belief"], ["bag-info"]])
def test_a_garbage_payload_is_refused_before_anything_is_published(tmp_path, argv):
    """A bag whose first /measurement payload is garbage (the rest intact): every bag command
    refuses it in one line naming the bag, the message (its number, topic, channel) and the
    type, before any message is published (replay) or any summary printed."""
    bag = tmp_path / "garbage.mcap"
    index = _sample_with_garbage(bag, "/measurement")
    proc = run_lightplace([*argv, str(bag)], timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert proc.stdout == "", "nothing replayed, rebuilt or summarised"
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"lightplace {argv[0]}: {bag}: message {index} (on /measurement, "
                               "channel "), lines[0]
    assert "does not decode as lightplace_msgs/msg/Measurement (7 bytes)" in lines[0]


@pytest.mark.parametrize("command", [["operator"], ["operator", "--web"], ["record", "-o", "x.mcap"]])
@pytest.mark.parametrize("ros_args, named", [
    (["--bogus"], "--bogus"), (["-p", "foo"], "'-p foo'"), (["-r"], "-r flag"),
    (["--log-level", "loud"], "'--log-level loud'"), (["--params-file", "/nowhere.yaml"], "/nowhere.yaml"),
    (["-r", "__node:=x", "--", "extra"], "'extra'")])
def test_bad_ros_arguments_are_a_usage_error_of_every_command_that_takes_them(
        tmp_path, monkeypatch, capsys, command, ros_args, named):
    """What follows ``--ros-args`` is checked once, by rcl's own parser, before the command
    starts ROS: a bad ROS argument is one line and exit 2, not an internal error."""
    from lightplace_ros.cli import main
    monkeypatch.chdir(tmp_path)
    start = time.process_time()
    assert main([*command, "--ros-args", *ros_args]) == 2
    out, err = capsys.readouterr()
    assert time.process_time() - start < FAIL_WITHIN_CPU_S and out == ""
    assert len(err.splitlines()) == 1 and "internal error" not in err, err
    assert err.startswith(f"lightplace {command[0]}: ") and named in err, err
    assert not list(tmp_path.iterdir()), "nothing written"


def test_bench_leaves_no_level_file_even_when_a_size_is_killed(tmp_path, monkeypatch):
    """The scaled level file a bench size runs on is written and removed by the bench process
    (the measuring child only gets its path): a child killed at its timeout leaves nothing in
    the temporary folder, and the file existed, whole, while the child ran."""
    from lightplace_ros.bench import scaling
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(scaling, "TIMEOUT_SECONDS", 0.5)
    seen = []
    real_run = subprocess.run

    def run(argv, **kwargs):
        level = Path(argv[3])
        seen.append((level.parent, level.name.endswith(".yaml"), "grid" in level.read_text()))
        return real_run(argv, **kwargs)
    monkeypatch.setattr(subprocess, "run", run)
    assert scaling._run_size(25, 10) == "did not finish 10 steps within 0.5 s"
    assert seen == [(tmp_path, True, True)]
    assert list(tmp_path.iterdir()) == []
