"""Run folders you can trust (issue 36, causes 1, 2, 3, 4, 5 and 7): a folder knows its kind
and who holds it, keeps what defines its run, numbers its starts itself; what can be checked
before the graph starts is refused in one line before a folder is made; while it runs, what it
waits for is on the screen. Most are checked on ``prepare_run`` and the CLI's pre-start
checks, without starting a graph."""
from __future__ import annotations

import json
import os
import pty
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from lightplace_ros.core.checkpoint import (CheckpointError, load_checkpoint, save_checkpoint,
                                            set_run_id)
from lightplace_ros.core.field.run_folder import LOCK_FILE, RECORD_FILE, acquire_lock
from lightplace_ros.core.params import params_file
from lightplace_ros.field_graph import FieldOptions, FieldRunError, prepare_run

ROOT = Path(__file__).resolve().parents[1]
LIGHTPLACE = [sys.executable, "-m", "lightplace_ros.cli"]
FIELD, REHEARSAL = FieldOptions(), FieldOptions(rehearsal=True)


@pytest.fixture(autouse=True)
def no_config_folder(tmp_path, monkeypatch):
    """No config folder is named or made: the package's files (as on a fresh install)."""
    monkeypatch.delenv("LIGHTPLACE_CONFIG_DIR", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    yield
    set_run_id("")


def _env(tmp_path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "LIGHTPLACE_CONFIG_DIR"}
    return {**env, "XDG_CONFIG_HOME": str(tmp_path / "xdg"), "HOME": str(tmp_path / "home"),
            **extra}


def _cli(tmp_path, *argv, env=None, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run([*LIGHTPLACE, *argv], capture_output=True, text=True, cwd=ROOT,
                          env=env or _env(tmp_path), timeout=timeout, stdin=subprocess.DEVNULL)


def _one_line(done: subprocess.CompletedProcess, command: str, *names: str) -> str:
    """The refusal: exit 2 and one line ``lightplace <command>: ...`` naming ``names``."""
    assert done.returncode == 2, (done.returncode, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"lightplace {command}: "), done.stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


def _run(tmp_path, options=FIELD, name="runs"):
    return prepare_run(params_file("field.yaml"), options, tmp_path / name)


def _saved(run, node="planner", data=None):
    """A node's checkpoint as the node saves it (stamped with the run's id)."""
    set_run_id(run.run_id)
    save_checkpoint(run.checkpoint(node), data or {"step": 0})
    set_run_id("")


# --- cause 1: a rehearsal never drives the robot ----------------------------------------------
def test_a_rehearsal_never_resumes_a_field_folder_and_a_field_run_no_rehearsal(tmp_path):
    field, rehearsal = _run(tmp_path), _run(tmp_path, REHEARSAL)
    _saved(field), _saved(rehearsal)
    assert json.loads((field.folder / RECORD_FILE).read_text())["kind"] == "field"
    with pytest.raises(FieldRunError, match="a field run's .*lightplace field --resume"):
        prepare_run("unused", REHEARSAL, resume=field.folder)
    with pytest.raises(FieldRunError, match="a rehearsal's .*lightplace rehearse --resume"):
        prepare_run("unused", FIELD, resume=rehearsal.folder)
    # the commands refuse in one line, before anything starts (no new start, no logs)
    _one_line(_cli(tmp_path, "rehearse", "--resume", str(field.folder)), "rehearse",
              "the real robot", "lightplace field --resume")
    _one_line(_cli(tmp_path, "field", "--resume", str(rehearsal.folder)), "field",
              "lightplace rehearse --resume")
    assert not (field.folder / "logs").exists() and not (rehearsal.folder / "logs").exists()


def test_a_folder_without_a_record_is_judged_by_its_options_never_as_a_rehearsal_by_default(
        tmp_path):
    """A folder of an older lightplace (no record): run.yaml says what it is; one that does not
    say is refused (never taken for a rehearsal, nor for the real robot)."""
    field = _run(tmp_path)
    _saved(field)
    (field.folder / RECORD_FILE).unlink()
    with pytest.raises(FieldRunError, match="a field run's"):
        prepare_run("unused", REHEARSAL, resume=field.folder)
    options = yaml.safe_load((field.folder / "run.yaml").read_text())
    del options["rehearsal"]
    (field.folder / "run.yaml").write_text(yaml.safe_dump(options))
    with pytest.raises(FieldRunError, match="cannot tell a field run from a rehearsal"):
        prepare_run("unused", REHEARSAL, resume=field.folder)


# --- cause 2: one graph at a time on a folder ---------------------------------------------------
_HOLD = ("import sys, time; from pathlib import Path; "
         "from lightplace_ros.core.field.run_folder import acquire_lock; "
         "acquire_lock(Path(sys.argv[1]), 'lightplace rehearse --resume (test)'); "
         "print('held', flush=True); {then}")


def _holder(folder: Path, then: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", _HOLD.format(then=then), str(folder)],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_start_on_a_held_folder_is_refused_naming_the_holder(tmp_path):
    run = _run(tmp_path, REHEARSAL)
    _saved(run)
    holder = _holder(run.folder, "time.sleep(60)")
    try:
        done = _cli(tmp_path, "rehearse", "--resume", str(run.folder))
        _one_line(done, "rehearse", "is in use", f"pid {holder.pid}", socket.gethostname(),
                  "lightplace rehearse --resume (test)")
        with pytest.raises(Exception, match=f"pid {holder.pid}"):
            acquire_lock(run.folder, "again")
    finally:
        holder.kill()
        holder.wait()


def test_the_lock_of_a_dead_holder_is_taken_over_and_said(tmp_path):
    run = _run(tmp_path, REHEARSAL)
    dead = _holder(run.folder, "import os; os.kill(os.getpid(), 9)")
    dead.wait()
    lock = acquire_lock(run.folder, "me")
    try:
        assert lock.taken_over["pid"] == dead.pid
    finally:
        lock.release()
    again = acquire_lock(run.folder, "me")     # released cleanly: nothing to take over
    assert again.taken_over is None
    again.release()
    assert (run.folder / LOCK_FILE).read_text() == ""


# --- cause 3: a resumed run is the run that stopped ----------------------------------------------
def test_the_run_keeps_its_own_level_and_says_when_the_original_changed(tmp_path):
    config = tmp_path / "config"
    (config / "levels").mkdir(parents=True)
    level = config / "levels" / "room.yaml"
    level.write_text(params_file("levels/field.yaml").read_text())
    params = config / "field.yaml"
    params.write_text(params_file("field.yaml").read_text().replace('level: "field"',
                                                                    f'level: "{level}"'))
    run = prepare_run(params, FIELD, tmp_path / "runs")
    _saved(run)
    assert run.node_setting("belief", "level") == str(run.folder / "level.yaml")
    level.write_text(level.read_text().replace("spacing: 0.35", "spacing: 0.5"))
    again = prepare_run("unused", FIELD, resume=run.folder)
    assert again.node_setting("belief", "level") == str(run.folder / "level.yaml")
    assert "spacing: 0.35" in (run.folder / "level.yaml").read_text()
    assert any(str(level) in note and "keeps its copy" in note for note in again.notes)


@pytest.mark.parametrize("edited", ["params.yaml", "run.yaml", "level.yaml"])
def test_a_settings_file_edited_after_the_start_is_refused(tmp_path, edited):
    run = _run(tmp_path)
    _saved(run)
    path = run.folder / edited
    path.write_text(path.read_text().replace("steps: 70", "steps: 1") + "\n# edited\n")
    with pytest.raises(FieldRunError, match=f"{edited} was edited after the run started"):
        prepare_run("unused", FIELD, resume=run.folder)


def test_a_checkpoint_of_another_run_is_refused_by_name(tmp_path):
    mine, other = _run(tmp_path), _run(tmp_path, name="other")
    _saved(mine, "placer")
    _saved(other, "planner")
    for slot in other.folder.glob("checkpoints/planner.json.*"):
        (mine.folder / "checkpoints" / slot.name).write_bytes(slot.read_bytes())
    with pytest.raises(FieldRunError, match=r"planner\.json belongs to run .*not to this run"):
        prepare_run("unused", FIELD, resume=mine.folder)
    set_run_id(mine.run_id)     # what the node itself finds when it loads it
    with pytest.raises(CheckpointError, match="belongs to run"):
        load_checkpoint(mine.checkpoint("planner"))
    assert load_checkpoint(mine.checkpoint("placer"))["run_id"] == mine.run_id


def test_a_resume_that_finds_no_checkpoints_is_refused(tmp_path):
    run = _run(tmp_path)
    with pytest.raises(FieldRunError, match="has no checkpoints.*start a new run"):
        prepare_run("unused", FIELD, resume=run.folder)


# --- cause 7: start numbers from the folder's record -------------------------------------------
def test_start_numbers_come_from_the_record_and_never_reuse_logs(tmp_path):
    """A ``--part robot`` folder has no recorder and no bag; a removed bag is no lost start."""
    run = _run(tmp_path)
    assert run.start == 1 and run.log_dir.name == "start_1"
    _saved(run, "light_sensor")
    run.log_dir.mkdir(parents=True)
    (run.log_dir / "light_sensor.err").write_text("start 1\n")
    second = prepare_run("unused", FIELD, resume=run.folder)
    assert second.start == 2 and second.log_dir.name == "start_2" and second.bag.name == "bag_2.mcap"
    (run.folder / "bag_2.mcap").write_bytes(b"")
    (run.folder / "bag_2.mcap").unlink()        # the bag is gone, the record keeps the start
    third = prepare_run("unused", FIELD, resume=run.folder)
    assert third.start == 3
    assert (run.log_dir / "light_sensor.err").read_text() == "start 1\n"
    starts = json.loads((run.folder / RECORD_FILE).read_text())["starts"]
    assert [s["start"] for s in starts] == [1, 2, 3] and starts[0]["pid"] == os.getpid()


# --- cause 4: fail before the start ----------------------------------------------------------------
def _no_run_folder(tmp_path) -> None:
    runs = tmp_path / "runs"
    assert not runs.exists() or not any(runs.iterdir()), list(runs.iterdir())


@pytest.fixture
def bad_params(tmp_path):
    path = tmp_path / "bad.yaml"
    return path


@pytest.mark.parametrize("text, names", [
    ('/**:\n  ros__parameters:\n    steps: "three"\n', ["/**.steps", "whole number", "'three'"]),
    ("light_sensor:\n  ros__parameters:\n    sensor_intensity_constant: abc\n",
     ["light_sensor.sensor_intensity_constant", "a number", "'abc'"]),
    ("serial_lux:\n  ros__parameters:\n    line_format: '([0-9]+) ([a-z]+)'\n",
     ["serial_lux.line_format", "2 capturing groups"]),
    ('/**:\n  ros__parameters:\n    level: "no_such_room"\n', ["no_such_room"]),
])
def test_bad_settings_are_refused_before_a_run_folder_is_made(tmp_path, bad_params, text, names):
    bad_params.write_text(text)
    done = _cli(tmp_path, "rehearse", "--runs-dir", str(tmp_path / "runs"), "--params-file",
                str(bad_params))
    _one_line(done, "rehearse", *names)
    _no_run_folder(tmp_path)


def test_a_real_runs_device_and_ports_are_checked_before_the_start(tmp_path):
    runs = ["--runs-dir", str(tmp_path / "runs")]
    os.mkfifo(tmp_path / "fifo")
    for device, says in ((tmp_path / "none", "no such device"), (tmp_path, "is a folder"),
                         (tmp_path / "fifo", "not a character device")):
        _one_line(_cli(tmp_path, "field", *runs, "--device", str(device)), "field",
                  f"--device {device}", says)
    _one_line(_cli(tmp_path, "field", *runs, "--device", "/dev/null", "--foxglove", "70000"),
              "field", "--foxglove", "70000", "1..65535")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        _one_line(_cli(tmp_path, "rehearse", *runs, "--operator", "web", "--web-port", str(port)),
                  "rehearse", f"127.0.0.1:{port}")
    _one_line(_cli(tmp_path, "rehearse", *runs, "--operator", "web", "--web-bind",
                   "192.0.2.1"), "rehearse", "cannot listen on 192.0.2.1")
    _no_run_folder(tmp_path)


def test_what_the_run_waits_for_is_shown_once_per_period():
    from lightplace_ros.cli.field_checks import SHOW_AGAIN_S, WaitingLines
    now = [0.0]
    lines = WaitingLines(clock=lambda: now[0])
    silent = "[serial_lux] [ERROR] [17.5] [serial_lux]: light sensor on /dev/x silent: no reading for {} s"
    assert lines(silent.format(2.0)) == ("serial_lux: ERROR: light sensor on /dev/x silent: no "
                                         "reading for 2.0 s")
    now[0] = 2.0
    assert lines(silent.format(4.0)) is None                 # the same wait, said just now
    assert lines("[belief] [INFO] [17.5] [belief]: factor-graph belief") is None
    assert lines("[turtlebot_bridge] [WARN] [18.0] [turtlebot_bridge]: waiting for the "
                 "robot's pose") is not None                 # another wait: its own line
    skipped = "[serial_lux] [WARN] [19.0] [serial_lux]: skipped a line from /dev/x (no match, {} so far): {!r}"
    assert lines(skipped.format(1, "Light: 412 lx")) is not None
    assert lines(skipped.format(9, "Light: 415 lx")) is None  # another line, the same cause
    now[0] = SHOW_AGAIN_S + 0.5
    assert lines(silent.format(12.0)).endswith("12.0 s")     # it lasts: said again


# --- cause 5: a named config folder ----------------------------------------------------------------
def test_a_named_config_folder_that_is_missing_or_no_folder_is_an_error(tmp_path):
    runs = ["--runs-dir", str(tmp_path / "runs")]
    _one_line(_cli(tmp_path, "rehearse", *runs, "--config-dir", str(tmp_path / "typo")),
              "rehearse", "--config-dir", "no such folder")
    (tmp_path / "file").write_text("x")
    _one_line(_cli(tmp_path, "rehearse", *runs, env=_env(tmp_path, LIGHTPLACE_CONFIG_DIR=str(
        tmp_path / "file"))), "rehearse", "$LIGHTPLACE_CONFIG_DIR", "not a folder")
    (tmp_path / "empty").mkdir()
    _one_line(_cli(tmp_path, "field", *runs, "--config-dir", str(tmp_path / "empty")), "field",
              "has no field.yaml")
    _no_run_folder(tmp_path)
    from lightplace_ros.field_config import field_params_file
    assert field_params_file() == params_file("field.yaml")      # none named: the package's


# --- speak during it, and one graph at a time (real graphs) -----------------------------------------
@pytest.mark.timeout(1200)
@pytest.mark.slow(reason="starts the field graph (about 10 nodes) until both waits are shown")
def test_a_field_run_without_robot_and_sensor_says_what_it_waits_for(ros_isolation, tmp_path):
    """No Kobuki driver, a sensor device (a pseudo-terminal) that never writes: both are on the
    screen, without -v, one line each."""
    master, slave = pty.openpty()
    device = os.ttyname(slave)
    proc = subprocess.Popen([*LIGHTPLACE, "field", "--runs-dir", str(tmp_path / "runs"),
                             "--device", device, "--domain-id", str(ros_isolation.domain_id),
                             "--steps", "2", "--timeout", "600"],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=ros_isolation.env, cwd=ROOT, start_new_session=True)
    seen, wanted = [], {"pose": r"turtlebot_bridge: WARN: waiting for the robot's pose",
                        "sensor": rf"serial_lux: ERROR: light sensor on {device} silent"}
    try:
        for line in proc.stderr:
            seen.append(line.rstrip())
            if all(any(re.search(p, s) for s in seen) for p in wanted.values()):
                break
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(60)
        os.close(master)
        os.close(slave)
    text = "\n".join(seen)
    for pattern in wanted.values():
        assert len(re.findall(pattern, text)) == 1, text
    assert f"settings: {params_file('field.yaml')}" in text


def _started_lock_holder(folder: Path, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while f'"pid": {proc.pid}' not in (folder / LOCK_FILE).read_text():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)


@pytest.mark.timeout(1500)
@pytest.mark.slow(reason="a short rehearsal, killed after its first step and resumed")
def test_two_resumes_of_one_folder_the_second_refused_the_first_ends_with_its_result(
        ros_isolation, tmp_path):
    from rehearsal_helpers import kill_all, kill_leftovers, start_rehearsal, wait_for_log
    runs = tmp_path / "runs"
    try:
        first = start_rehearsal(ros_isolation, runs, "--steps", "2", "--no-survey",
                                "--time-scale", "4", "-q", name="first")
        wait_for_log(first, "light_sensor", r"measured step 1\b", 600)
        kill_all(first)
        folder = first.folder
        resumed = start_rehearsal(ros_isolation, runs, "--resume", str(folder), "-q",
                                  name="resumed")
        _started_lock_holder(folder, resumed.proc, 120)
        second = _cli(tmp_path, "rehearse", "--resume", str(folder), env=ros_isolation.env)
        _one_line(second, "rehearse", "is in use", f"pid {resumed.proc.pid}")
        assert resumed.wait(900) == 0, resumed.stderr()[-3000:]
        assert (folder / "field_result.json").is_file()
    finally:
        kill_leftovers()
