"""Bad input on the field surfaces that reached Python internals (issue 36, causes 6, 8, 9): the
operator page's answers and token, its event streams of pages that went away, a run folder's
damaged files and bag copies, the operator prompt's closed input, the typed hand-over of
``lightplace record``. Each runs without ROS (or stops before ROS starts) and takes a second.
"""
from __future__ import annotations

import asyncio
import logging
import time

import pytest

from lightplace_ros.core.light.world import World

pytestmark = pytest.mark.timeout(120)


# --- the operator page's HTTP answers ------------------------------------------------------
def _page(need_token: bool = False, token: str = "secret-token"):
    from lightplace_ros.operator_request import Placement
    from lightplace_ros.operator_web.board import Board
    from lightplace_ros.operator_web.server import make_app
    board = Board(World(nx=4, ny=4), steps=3)
    board.open(Placement(board.world, [[0.2, 0.2]], None, 1, 0, 60.0, time.monotonic()))
    return board, make_app(board, "127.0.0.1", token, need_token)


async def _post(app, body, headers=None, raw: bool = False):
    from aiohttp.test_utils import TestClient, TestServer
    async with TestClient(TestServer(app)) as client:
        kwargs = {"data": body} if raw else {"json": body}
        response = await client.post("/answer", headers=headers or {}, **kwargs)
        return response.status, await response.text()


@pytest.mark.parametrize("body, named", [
    ('{"action": "confirm", "config_id": 1e400, "step": 0}', "'config_id' must be a whole number"),
    ('{"action": "confirm", "config_id": 1, "step": -1}', "'step' must be a whole number"),
    ('{"action": "confirm", "config_id": 1.5, "step": 0}', "1.5"),
    ('{"action": "confirm", "config_id": true, "step": 0}', "'config_id'"),
    ('{"action": "confirm", "step": 0}', "'config_id' is missing"),
    ('{"action": "move", "config_id": 1, "step": 0, "light": 1, "x": NaN, "y": 0}', "'x' must be a finite"),
    ('{"action": "move", "config_id": 1, "step": 0, "light": 1, "x": 0.2, "y": "a"}', "'y'"),
    ('[1, 2]', "JSON object"),
    ('{"config_id": 1, "step": 0}', "'action'"),
    ('{"action": "confirm", ', "bad answer"),
    # a key twice (the last won), a field no answer has (ignored), JSON nested too deep (a 500)
    ('{"action": "confirm", "config_id": 1, "step": 0, "action": "abort"}', "'action' is given twice"),
    ('{"action": "confirm", "config_id": 1, "step": 0, "lights": 2}', "unknown field(s) lights"),
    ('{"a":' * 5000 + '1' + '}' * 5000, "nested too deep"),
])
def test_a_bad_answer_is_a_400_naming_the_field(body, named):
    """Whatever a page (or anyone with the token) posts, a malformed answer is HTTP 400 with
    the field and what it must be, never a 500 (``config_id: 1e400`` was one: int(inf))."""
    board, app = _page()
    status, text = asyncio.run(_post(app, body, {"X-Lightplace-Token": "secret-token",
                                                 "Content-Type": "application/json"}, raw=True))
    assert status == 400, text
    assert named in text, text
    assert board.outcome is None, "nothing was answered"


def test_a_good_answer_still_confirms():
    board, app = _page()
    status, text = asyncio.run(_post(app, {"action": "confirm", "config_id": 1, "step": 0},
                                     {"X-Lightplace-Token": "secret-token"}))
    assert status == 200, text
    assert board.outcome is not None and board.outcome.accepted


@pytest.mark.parametrize("headers, named", [({}, "needs the X-Lightplace-Token header"),
                                            ({"X-Lightplace-Token": "wrong"}, "is not this page's token")])
def test_a_wrong_token_is_not_called_a_missing_header(headers, named):
    _, app = _page()
    status, text = asyncio.run(_post(app, {"action": "abort", "config_id": 1, "step": 0}, headers))
    assert status == 403 and named in text, text


def test_a_page_that_goes_away_leaves_no_traceback_in_the_log(caplog):
    """An event stream whose client is gone (a phone locked mid-stream: the connection reset)
    ends quietly: no 'Error handling request' with a traceback in the operator's log for each
    page that went away."""
    import socket
    import struct

    from aiohttp import web
    board, app = _page()

    async def go():
        runner = web.AppRunner(app, handle_signals=False, shutdown_timeout=0.5)
        await runner.setup()
        await web.TCPSite(runner, "127.0.0.1", 0).start()
        port = runner.addresses[0][1]
        try:
            for _ in range(3):
                reader, writer = await asyncio.open_connection("127.0.0.1", port)
                writer.write(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                await writer.drain()
                await reader.readuntil(b"data:")             # the first state arrived
                writer.get_extra_info("socket").setsockopt(   # closed with a reset
                    socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                writer.close()
                for k in range(5):                           # the board changes: writes follow
                    board.update(step=k)
                    await asyncio.sleep(0.05)
        finally:
            await runner.cleanup()
    with caplog.at_level(logging.DEBUG):
        asyncio.run(go())
    logged = [r.getMessage() for r in caplog.records if r.exc_info or r.levelno >= logging.ERROR]
    assert not logged, logged


# --- a run folder's files ------------------------------------------------------------------
@pytest.fixture
def run_folder(tmp_path, monkeypatch):
    from lightplace_ros.core.params import params_file
    from lightplace_ros.field_graph import FieldOptions, prepare_run
    params = params_file("field.yaml")   # the package's
    run = prepare_run(params, FieldOptions(), tmp_path / "runs")
    return run.folder, lambda: prepare_run(params, FieldOptions(), tmp_path / "runs",
                                           resume=run.folder)


def test_a_copy_of_a_bag_does_not_block_a_resume(run_folder):
    """``bag_1 (copy).mcap`` beside the run's bags is not a start of the run (it was
    ``int('1 (copy)')``: an internal error on every resume)."""
    from lightplace_ros.field_graph import start_numbers
    folder, _ = run_folder
    for name in ("bag_1.mcap", "bag_1.1.mcap", "bag_1 (copy).mcap", "bag_x.mcap", "bag_2.mcap.bak",
                 "bag_3.mcap"):
        (folder / name).write_bytes(b"")
    assert start_numbers(folder) == [1, 3]


@pytest.mark.parametrize("text, named", [
    ("- 1\n", "expected a mapping"), ("colour: red\n", "unknown option(s) colour"),
    ("time_scale: [1]\n", "time_scale must be"), ("web_port: abc\n", "web_port must be int"),
    ("rehearsal: 1\n", "rehearsal must be bool")])
def test_a_damaged_options_file_is_refused_by_name(run_folder, text, named):
    """An edited ``run.yaml``: one FieldRunError naming the file and the entry, not
    ``FieldOptions.__init__() got an unexpected keyword argument``."""
    from lightplace_ros.field_graph import FieldRunError
    folder, resume = run_folder
    (folder / "run.yaml").write_text(text)
    with pytest.raises(FieldRunError) as refused:
        resume()
    assert named in str(refused.value) and "run.yaml" in str(refused.value)
    assert "__init__" not in str(refused.value)


@pytest.mark.parametrize("text, named", [
    ("- 1\n", "expected a mapping"), ("planner: [1]\n", "section 'planner'"),
    ("/**: 3\n", "section '/**'"), ("planner:\n  ros__parameters: [1]\n", "section 'planner'")])
def test_a_damaged_params_file_is_refused_by_name(tmp_path, text, named):
    """A run's params file of the wrong shape is refused naming the section (it was 'list
    indices must be integers' or an AttributeError further on)."""
    import yaml

    from lightplace_ros.field_graph import FieldRunError, check_parameter_sections
    with pytest.raises(FieldRunError, match="params.yaml") as refused:
        check_parameter_sections(yaml.safe_load(text), tmp_path / "params.yaml")
    assert named in str(refused.value)


# --- the commands' hand-over ---------------------------------------------------------------
@pytest.mark.parametrize("period", ["0.00001", "1e300"])
def test_record_hands_its_values_over_typed(tmp_path, monkeypatch, period):
    """``lightplace record --flush-period 0.00001`` hands the recorder a number (it was the
    YAML string '1e-05': the node refused it), as the launcher does for its nodes; a path
    with `` #`` stays whole."""
    from lightplace_ros.cli import main
    from lightplace_ros.nodes import recorder_node
    from lightplace_ros.nodes._spin import command_line_parameters
    calls = []
    monkeypatch.setattr(recorder_node, "main", lambda argv, **kw: calls.append(argv) or 0)
    out = tmp_path / "a #1.mcap"
    assert main(["record", "-o", str(out), "-q", "--flush-period", period, "/a", "b"]) == 0
    values = {p.name: p.value for p in command_line_parameters(calls[0])}
    assert values == {"output": str(out), "topics": ["/a", "b"], "flush_period": float(period)}
    assert type(values["flush_period"]) is float


def test_operator_at_the_end_of_its_input_says_so_and_exits_1(capsys, monkeypatch):
    """The terminal operator with its input closed (``< /dev/null``) while no request is open
    cannot answer one: one line saying so, exit 1 (``EXIT_INPUT_CLOSED``), not a silent 0."""
    from lightplace_ros.nodes._spin import NodeFinished
    from lightplace_ros.operator_prompt import EXIT_INPUT_CLOSED, Terminal, TerminalFront

    class Closed(Terminal):
        def read(self) -> str:
            self.closed = True
            return ""
    front = TerminalFront(Closed())
    with pytest.raises(NodeFinished) as finished:
        front.idle()
    assert finished.value.code == EXIT_INPUT_CLOSED == 1
    assert "closed" in finished.value.message


# --- the serial sensor node ----------------------------------------------------------------
def test_a_folder_as_the_sensor_device_is_refused_for_good(tmp_path):
    """``device`` naming a folder: opening it works on Linux, the first read raised
    IsADirectoryError (a traceback, three respawns); it is refused at open, not retried."""
    pytest.importorskip("rclpy")
    from lightplace_ros.nodes.serial_lux_node import DeviceRefused, open_device
    with pytest.raises(DeviceRefused, match="is a folder, not a device"):
        open_device(str(tmp_path))


def test_the_serial_node_on_a_folder_exits_2_with_one_line(tmp_path, ros_isolation):
    """Exit 2 (the launcher respawns no exit 2) and one line naming the folder."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "lightplace_ros.nodes.serial_lux_node",
                           "--ros-args", "-r", "__node:=serial_lux", "-p", f"device:={tmp_path}"],
                          env=ros_isolation.env, capture_output=True, text=True, timeout=90)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("serial_lux: ") and f"{tmp_path} is a folder" in lines[0]


# --- a Ray sweep's end ---------------------------------------------------------------------
def test_a_ray_instance_process_left_after_shutdown_is_ended(tmp_path, monkeypatch):
    """``ray.shutdown()`` does not wait for every process of a local instance (under load one
    was left after SIGHUP): the engine ends whatever still names the instance's session
    folder, even a process that ignores SIGTERM, and only then removes the folder."""
    import os
    import signal
    import subprocess
    import sys

    from lightplace_ros.experiments import ray_engine
    session = tmp_path / "lightplace-ray-test"
    session.mkdir()
    # a 'raylet' naming the session folder, and its 'worker', retitled: found as its child
    stray = subprocess.Popen([sys.executable, "-c", "import signal, subprocess, sys, time; "
                              "signal.signal(signal.SIGTERM, signal.SIG_IGN); w = subprocess.Popen("
                              "[sys.executable, '-c', 'import signal, time; signal.signal(signal."
                              "SIGTERM, signal.SIG_IGN); print(1, flush=True); time.sleep(120)']); "
                              "time.sleep(120)", f"--temp-dir={session}"], stdout=subprocess.PIPE)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        assert stray.stdout.readline() == b"1\n"     # the worker's SIGTERM handler is set
        worker = ray_engine.instance_processes(str(session)) - {
            (stray.pid, ray_engine._identity(stray.pid)[2])}
        assert len(worker) == 1
        (worker_pid, _), = worker

        class FakeRay:   # a sweep with nothing to run but its instance's end
            class exceptions:
                RayTaskError = RayError = RuntimeError

            @staticmethod
            def cluster_resources():
                return {"CPU": 1}

            @staticmethod
            def nodes():
                return [{"Alive": True}]

            @staticmethod
            def shutdown():   # ends the 'raylet' but not its worker, which ignores SIGTERM
                stray.kill()
                stray.wait()

        engine = ray_engine.RayEngine.__new__(ray_engine.RayEngine)
        engine._ray, engine.address, engine.workers, engine._task = FakeRay, None, 1, None
        monkeypatch.setattr(ray_engine, "END_GRACE_S", 0.5)

        def connect():
            engine._temp_dir = str(session)
            raise KeyboardInterrupt   # the SIGHUP arrives right after the instance started
        engine._connect = connect
        with pytest.raises(KeyboardInterrupt):
            engine.run([object()], lambda *a, **k: None, lambda line: None)
        assert not ray_engine._alive(worker_pid), "the instance's worker is left"
        assert other.poll() is None, "a process of no instance is not touched"
        assert not session.exists()
    finally:
        for proc in (stray, other):
            proc.kill()
            proc.wait()
        for pid, _ in locals().get("worker", ()):
            if ray_engine._alive(pid):
                os.kill(pid, signal.SIGKILL)


# --- settings every node would refuse at its start ------------------------------------------
@pytest.mark.parametrize("command", ["rehearse", "field"])
@pytest.mark.parametrize("line, value, named", [
    ("steps:", "0", "steps must be an integer in 1..2147483647, got 0"),
    ("trigger:", "sometimes", "trigger must be one of"),
    ("fixed_brightness:", "2.0", "fixed_brightness must be in [0, 1]"),
])
def test_a_mission_setting_the_nodes_refuse_is_refused_before_the_start(
        tmp_path, monkeypatch, capsys, command, line, value, named):
    """A params file whose mission setting every node refuses at its start (``steps: 0``):
    one line and exit 2 before the graph starts or a run folder is made, not exit 1 from
    inside a started graph."""
    import re

    from lightplace_ros.cli import main
    from lightplace_ros.core.params import params_file
    text = params_file("field.yaml").read_text()
    edited = re.sub(rf"^(\s+){re.escape(line)} .*$", rf"\g<1>{line} {value}", text, count=1,
                    flags=re.M)
    assert edited != text
    params = tmp_path / "params.yaml"
    params.write_text(edited)
    device = tmp_path / "no_device"      # field: a missing device would be refused first
    monkeypatch.chdir(tmp_path)
    argv = [command, "--params-file", str(params), "--runs-dir", str(tmp_path / "runs")]
    if command == "field":
        import os
        device = "/dev/null" if os.path.exists("/dev/null") else str(device)
        argv += ["--device", device]
    code = main(argv)
    err = capsys.readouterr().err
    if command == "field" and "device" in err and named not in err:
        pytest.skip(f"this machine's device check comes first: {err.strip()}")
    assert code == 2, err
    assert err.startswith(f"lightplace {command}: params file {params}") and named in err, err
    assert not list((tmp_path / "runs").glob("*")) if (tmp_path / "runs").exists() else True


def test_lightplace_operator_with_its_input_closed_exits_1_with_one_line(ros_isolation):
    """``lightplace operator < /dev/null``: it said it was ready and exited 0 (or waited
    forever); now one line under the command's name, exit 1."""
    import subprocess
    import sys
    from pathlib import Path
    proc = subprocess.run([str(Path(sys.executable).parent / "lightplace"), "operator"],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120,
                          env=ros_isolation.env)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1] == ("lightplace operator: the input (stdin) is closed: nobody can answer a "
                         "light request here; run lightplace operator in a terminal, or with --web")
    assert "Traceback" not in proc.stderr


# --- node parameters the nodes refuse: refused before the start, by the node's own rule ------
@pytest.mark.parametrize("command, section, line, named", [
    ("rehearse", "planner", "on_blocked: sideways", "planner.on_blocked must be 'pause'"),
    ("rehearse", "/**", "on_blocked: sideways", "/**.on_blocked (for node planner) must be"),
    ("field", "serial_lux", "baud: 1234", "serial_lux.baud must be one of 9600,"),
    ("rehearse", "field_survey", "survey_stride: 0", "field_survey.survey_stride must be >= 1"),
    ("rehearse", "light_sensor", "buffer_timeout: 5", "written with a decimal point (5.0"),
    ("rehearse", "turtlebot_bridge", "grid_yaw: .inf", "grid_yaw must be a number (finite"),
    ("rehearse", "planner", None, "section 'planner' must be a mapping"),
])
def test_a_node_parameter_the_node_refuses_is_refused_before_a_folder_is_made(
        tmp_path, monkeypatch, capsys, command, section, line, named):
    """A params-file value a node refuses at its start (its rule in ``core.node_rules``), a
    double written as a whole number (rcl types it an integer), a non-finite number, a
    section that is no mapping: one line and exit 2 before the graph starts, no run folder
    and nothing in the current folder (``--runs-dir`` was made there as a literal ``~``)."""
    import yaml

    from lightplace_ros.cli import main
    from lightplace_ros.core.params import params_file
    data = yaml.safe_load(params_file("field.yaml").read_text())
    if line:
        data.setdefault(section, {"ros__parameters": {}})["ros__parameters"].update(
            yaml.safe_load(line))
    else:
        data[section] = [1, 2]
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(data))
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = [command, "--params-file", str(params)]
    if command == "field":
        argv += ["--device", "/dev/null"]
    start = time.process_time()
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.splitlines()) == 1 and named in err, err
    assert err.startswith(f"lightplace {command}: params file "), err
    assert time.process_time() - start < 5.0
    assert list(work.iterdir()) == [], "nothing made in the current folder"


def test_the_node_and_the_pre_start_check_read_one_rule():
    """The serial driver's speeds and the bridge's pose sources are the rules' (one
    definition); a rule's words are what its refusal says."""
    pytest.importorskip("rclpy")
    from lightplace_ros.core.field.pose_source import SOURCES
    from lightplace_ros.core.node_rules import BAUDS, POSE_SOURCES, rule, value_problems
    from lightplace_ros.nodes import serial_lux_node
    assert set(serial_lux_node._BAUDS) <= set(BAUDS) and 115200 in serial_lux_node._BAUDS
    assert set(POSE_SOURCES) == set(SOURCES)
    assert value_problems("serial_lux", {"baud": 1234}) == [
        ("serial_lux", "baud", rule("serial_lux", "baud").problem(1234))]
    assert value_problems("/**", {"baud": 115200, "on_blocked": "avoid", "unruled": 1}) == []


def test_the_serial_node_refuses_a_baud_in_the_words_of_the_pre_start_check(ros_isolation):
    import subprocess
    import sys

    from lightplace_ros.core.node_rules import rule
    proc = subprocess.run([sys.executable, "-m", "lightplace_ros.nodes.serial_lux_node",
                           "--ros-args", "-r", "__node:=serial_lux", "-p", "baud:=1234"],
                          env=ros_isolation.env, capture_output=True, text=True, timeout=90)
    assert proc.returncode == 2, proc.stderr
    assert rule("serial_lux", "baud").problem(1234) in proc.stderr, proc.stderr


def test_every_value_a_field_run_sets_itself_is_refused_in_its_params_file(tmp_path):
    """What ``field_graph.node_parameters`` gives a node of a real run whatever the params
    file says is in ``field_checks.SET_BY_THE_RUN`` (with the checkpoint parameters), so a
    params file that sets it is refused instead of being ignored."""
    from lightplace_ros.cli.field_checks import set_by_the_run
    from lightplace_ros.core.params import params_file
    from lightplace_ros.field_graph import FieldOptions, field_nodes, node_parameters, prepare_run
    run = prepare_run(params_file("field.yaml"), FieldOptions(), tmp_path / "runs")
    for node in field_nodes(run.options):
        assert set(node_parameters(run, node)) <= set(set_by_the_run(node.name)), node.name


# --- the operator prompt's input -----------------------------------------------------------
@pytest.mark.parametrize("line", ["m 1 nan 0.2", "m 1 0.2 inf", "m 1 1e400 1", "m 1 x 1"])
def test_a_typed_move_to_no_position_is_refused_by_the_prompt(line):
    """``m 1 nan 0.2`` was a move to (nan, 0.2), refused only later as 'outside the workspace
    (nan, ...)'; a typed position must be two finite numbers."""
    from lightplace_ros.operator_prompt import parse_answer
    answer = parse_answer(line, 2, 7)
    assert answer.kind == "invalid" and "X and Y must be finite numbers" in answer.error
    assert parse_answer("m 1 0.5 1e-3", 2, 7).kind == "move"


def test_a_run_folder_entry_of_the_wrong_kind_is_refused_before_a_start_is_recorded(
        run_folder, capsys):
    """``logs`` made a file by hand: the resume failed with exit 1 ('Not a directory') after
    it had recorded a start; now one line, exit 2, the record untouched."""
    from lightplace_ros.cli import main
    folder, _ = run_folder
    record = (folder / "run_record.yaml").read_text()
    (folder / "logs").write_text("not a folder")
    assert main(["field", "--resume", str(folder)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "logs is a file, not a folder" in err, err
    assert (folder / "run_record.yaml").read_text() == record
