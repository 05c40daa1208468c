"""The process launcher: healthy graphs start and stop cleanly, failures name the node.

Real node processes, each test in its own ROS domain (conftest). Every wait is on a
condition with a deadline; nothing sleeps a fixed time.
"""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from lightplace_ros import ros_env
from lightplace_ros.launcher import GraphError, Launcher, NodeFailed, NodeSpec, load_graph

TALKER = NodeSpec(name="talker", module="lightplace_ros.nodes.smoke_talker")
LISTENER = NodeSpec(name="listener", module="lightplace_ros.nodes.smoke_listener",
                    parameters={"exit_when_done": False})
ANSWERED = "ApplyConfiguration accepted=True"
LIGHTPLACE = str(Path(sys.executable).parent / "lightplace")  # the venv's console script


def _python(name: str, code: str, **kwargs) -> NodeSpec:
    """A plain (non-ROS) process node running ``code``."""
    return NodeSpec(name=name, command=[sys.executable, "-c", code], **kwargs)


def _launcher(iso, nodes, **kwargs) -> Launcher:
    return Launcher(nodes, domain_id=iso.domain_id, run_dir=iso.run_dir, **kwargs)


@pytest.mark.quick       # the quick tier's launcher run: start, exchange, stop
def test_healthy_graph_exchanges_and_stops_within_10s_of_sigint(ros_isolation):
    with _launcher(ros_isolation, [TALKER, LISTENER]) as run:
        run.wait_for(lambda: ANSWERED in run.stdout("listener"), timeout=60)
        assert run.running() == {"talker": True, "listener": True}
        result = run.stop()
    assert result.ok, result.message
    # clean SIGINT exits, before the stop's escalation to SIGTERM (so within its sigint_timeout)
    assert result.returncodes == {"talker": 0, "listener": 0}
    assert "served ApplyConfiguration" in run.stdout("talker")
    assert list((ros_isolation.run_dir / "ros_log").iterdir()), "nodes logged elsewhere"


def test_graph_ends_when_shutdown_node_finishes(ros_isolation):
    listener = NodeSpec(name="listener", module="lightplace_ros.nodes.smoke_listener",
                        on_exit="shutdown")
    result = _launcher(ros_isolation, [TALKER, listener]).run(timeout=60)
    assert result.ok, result.message
    assert "'listener' finished" in result.message
    assert result.returncodes == {"talker": 0, "listener": 0}


def test_bad_parameter_fails_the_run_naming_the_node(ros_isolation):
    bad = NodeSpec(name="bad_listener", module="lightplace_ros.nodes.smoke_listener",
                   parameters={"n_lights": 0})
    result = _launcher(ros_isolation, [TALKER, bad]).run(timeout=60)
    assert not result.ok
    assert result.failed_node == "bad_listener"
    assert "'bad_listener' exited with code 2" in result.message
    assert "n_lights must be in 1..16, got 0" in result.stderr_tail
    assert "Traceback" not in result.stderr_tail
    assert result.returncodes["talker"] == 0


@pytest.mark.parametrize("code, described", [("sys.exit(3)", "code 3"),
                                             ("os.kill(os.getpid(), 11)", "-11 (SIGSEGV)")])
def test_crash_mid_run_is_reported_with_code_and_stderr(ros_isolation, code, described):
    crasher = _python("crasher", f"import os, sys; sys.stderr.write('boom\\n'); {code}")
    with _launcher(ros_isolation, [TALKER, crasher]) as run:
        with pytest.raises(NodeFailed) as failure:
            run.wait_for(lambda: False, timeout=60)
    result = failure.value.result
    assert result.failed_node == "crasher"
    assert described in result.message
    assert result.stderr_tail == "boom"
    # The talker is stopped while it may still be starting: 0 once its node runs; -SIGINT before
    # rclpy.init; 1 when SIGINT lands during the ROS wheels' bootstrap re-exec of the interpreter.
    assert result.returncodes["talker"] in (0, 1, -signal.SIGINT)


def test_sigterm_ends_a_node_cleanly(ros_isolation):
    with _launcher(ros_isolation, [TALKER]) as run:
        run.wait_for(lambda: "serving" in run.stdout("talker"), timeout=60)
        run.signal("talker", signal.SIGTERM)
        with pytest.raises(NodeFailed, match="'talker' exited with code 0"):
            run.wait_for(lambda: False, timeout=10)  # it was not meant to stop on its own
    assert run.result.returncodes == {"talker": 0}


@pytest.mark.parametrize("ignored, expected", [("SIGINT", -signal.SIGTERM),
                                               ("SIGINT, signal.SIGTERM", -signal.SIGKILL)])
def test_stop_escalates_when_signals_are_ignored(ros_isolation, ignored, expected):
    stubborn = _python("stubborn", "import signal\n"
                                   f"for s in (signal.{ignored},): signal.signal(s, signal.SIG_IGN)\n"
                                   "print('ready', flush=True)\nsignal.pause()")
    with _launcher(ros_isolation, [stubborn], sigint_timeout=0.5, sigterm_timeout=0.5) as run:
        run.wait_for(lambda: "ready" in run.stdout("stubborn"), timeout=30)
        result = run.stop()
    assert result.returncodes == {"stubborn": expected}


def test_cli_stops_cleanly_on_sigint(ros_isolation, tmp_path):
    graph = tmp_path / "graph.yaml"
    graph.write_text("nodes:\n"
                     "  - {name: talker, module: lightplace_ros.nodes.smoke_talker}\n"
                     "  - name: listener\n    module: lightplace_ros.nodes.smoke_listener\n"
                     "    parameters: {exit_when_done: false}\n")
    proc = subprocess.Popen([LIGHTPLACE, "launch", str(graph),
                             "--domain-id", str(ros_isolation.domain_id),
                             "--run-dir", str(tmp_path / "cli_run")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    deadline = time.monotonic() + 60
    seen = []
    try:
        while not any(ANSWERED in line for line in seen):
            seen.append(lines.get(timeout=max(0.1, deadline - time.monotonic())))
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_cli_exits_nonzero_naming_the_crashed_node(ros_isolation, tmp_path):
    graph = tmp_path / "graph.yaml"
    graph.write_text("nodes:\n  - {name: talker, module: lightplace_ros.nodes.smoke_talker,"
                     " parameters: {rate_hz: -1.0}}\n")
    proc = subprocess.run([LIGHTPLACE, "launch", str(graph),
                           "--domain-id", str(ros_isolation.domain_id), "--quiet"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "node 'talker' exited with code 2" in proc.stderr
    assert "rate_hz must be > 0, got -1.0" in proc.stderr


def test_isolated_env_sets_isolation_and_strips_bootstrap_leaks(tmp_path, monkeypatch):
    monkeypatch.setenv("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "1")
    monkeypatch.setenv("LD_LIBRARY_PATH", f"{sys.prefix}/lib:/opt/user/lib")
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "0")
    env = ros_env.isolated_env(tmp_path, 42)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_LOG_DIR"] == str(tmp_path / "ros_log")
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert "fast_discovery" in open(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read()
    assert env["LD_LIBRARY_PATH"] == "/opt/user/lib"
    assert "_ROS_WHEELS_BOOTSTRAP_COMPLETE" not in env and "ROS_LOCALHOST_ONLY" not in env
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        ros_env.isolated_env(tmp_path, 300)


def test_pick_domain_id_is_safe():
    assert ros_env.pick_domain_id() in ros_env.SAFE_DOMAIN_IDS


def test_requested_domain_id_flag_then_environment_then_a_free_one():
    assert ros_env.requested_domain_id(7, {"ROS_DOMAIN_ID": "9"}) == 7
    assert ros_env.requested_domain_id(None, {"ROS_DOMAIN_ID": " 9 "}) == 9
    assert ros_env.requested_domain_id(None, {"ROS_DOMAIN_ID": "0"}) == 0
    assert ros_env.requested_domain_id(None, {"ROS_DOMAIN_ID": ""}) in ros_env.SAFE_DOMAIN_IDS
    assert ros_env.requested_domain_id(None, {}) in ros_env.SAFE_DOMAIN_IDS
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID must be an integer in 0..232, not 'x1'"):
        ros_env.requested_domain_id(None, {"ROS_DOMAIN_ID": "x1"})
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID must be in 0..232, not 233"):
        ros_env.requested_domain_id(233, {})


def test_graph_with_a_bad_domain_id_says_so_in_one_line():
    proc = subprocess.run([LIGHTPLACE, "graph", "--domain-id", "500"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == ["lightplace graph: argument --domain-id: must be an integer "
                                        "in 0..232, got '500' (see lightplace graph --help)"]


def test_same_interpreter_children_keep_the_library_order(monkeypatch):
    monkeypatch.setenv("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "1")
    monkeypatch.setenv("LD_LIBRARY_PATH", f"/ws/install/msgs/lib:{sys.prefix}/lib")
    env = ros_env.same_interpreter_env({"ROS_DOMAIN_ID": "3"})
    assert env == {"ROS_DOMAIN_ID": "3", "_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1",
                   "LD_LIBRARY_PATH": f"/ws/install/msgs/lib:{sys.prefix}/lib"}


def test_graph_description_from_yaml_and_errors(tmp_path):
    path = tmp_path / "g.yaml"
    (tmp_path / "p.yaml").write_text("{}\n")
    path.write_text("nodes:\n  - {name: a, command: 'prog --flag', params_file: p.yaml,"
                    " parameters: {rate: 2.5, fast: true, xs: [1, 2]}, remaps: {x: /y}}\n")
    (spec,) = load_graph(path)
    assert spec.argv() == ["prog", "--flag", "--ros-args", "-r", "__node:=a", "--params-file",
                           str(tmp_path / "p.yaml"), "-p", "rate:=2.5", "-p", "fast:=true",
                           "-p", "xs:=[1, 2]", "-r", "x:=/y"]
    for bad, match in [({"nodes": [{"name": "a"}]}, "exactly one"),
                       ({"nodes": [{"name": "a", "module": "m", "colour": 1}]}, "unknown keys"),
                       ({"nodes": [{"name": "a", "module": "m", "on_exit": "x"}]}, "on_exit"),
                       ({"nodes": [{"name": "a", "module": "m"}] * 2}, "unique"),
                       ({"nodes": [{"module": "m"}]}, "needs a 'name'"),
                       ({"nodes": ["talker"]}, "must be a mapping"),
                       ({"nodes": [{"name": "a", "module": "m", "parameters": 3}]}, "parameters"),
                       ({"nodes": [{"name": "a", "module": "m", "params_file": "/no/such.yaml"}]},
                        "no such file"),
                       ({"nodes": []}, "non-empty")]:
        with pytest.raises(GraphError, match=match):
            load_graph(bad)


def _allowed_cpus(pid: int) -> set[str]:
    """The CPU list of every thread of process ``pid`` (/proc/<pid>/task/*/status)."""
    lists = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        for line in (task / "status").read_text().splitlines():
            if line.startswith("Cpus_allowed_list:"):
                lists.add(line.split(":", 1)[1].strip())
    return lists


def test_a_node_with_cpus_in_its_environment_runs_every_thread_there(ros_isolation):
    cpu = max(os.sched_getaffinity(0))
    talker = NodeSpec(name="talker", module="lightplace_ros.nodes.smoke_talker",
                      env={ros_env.CPUS_ENV: str(cpu)})
    with _launcher(ros_isolation, [talker, LISTENER]) as run:
        run.wait_for(lambda: ANSWERED in run.stdout("listener"), timeout=60)
        # the DDS and executor threads started after the pinning, so they inherit it
        assert _allowed_cpus(run.pid("talker")) == {str(cpu)}
        assert len(list(Path(f"/proc/{run.pid('talker')}/task").iterdir())) > 1
        run.stop()


def test_a_node_given_cpus_it_may_not_use_says_so_in_one_line(ros_isolation):
    outside = max(os.sched_getaffinity(0)) + 1
    bad = NodeSpec(name="talker", module="lightplace_ros.nodes.smoke_talker",
                   env={ros_env.CPUS_ENV: str(outside)})
    result = _launcher(ros_isolation, [bad]).run(timeout=60)
    assert not result.ok
    assert result.returncodes == {"talker": 2}
    allowed = ",".join(map(str, sorted(os.sched_getaffinity(0))))
    assert result.stderr_tail.strip().splitlines()[-1] == (
        f"talker: {ros_env.CPUS_ENV}='{outside}': this process may run only on CPUs {allowed}")


def test_cpu_list_from_the_environment():
    assert ros_env.cpus_from_env({}) is None
    assert ros_env.cpus_from_env({ros_env.CPUS_ENV: " "}) is None
    first = min(os.sched_getaffinity(0))
    assert ros_env.cpus_from_env({ros_env.CPUS_ENV: f"{first}, {first}"}) == {first}
    with pytest.raises(ValueError, match="is not a comma-separated list of CPU numbers"):
        ros_env.cpus_from_env({ros_env.CPUS_ENV: "0-1"})


# --- respawn --------------------------------------------------------------------------------
@pytest.fixture
def fast_respawn(monkeypatch):
    """Respawn after 0.1 s instead of RESPAWN_DELAY_S."""
    from lightplace_ros import launcher
    monkeypatch.setattr(launcher, "RESPAWN_DELAY_S", 0.1)


def _lives(name: str, lives: Path, then: str, **kwargs) -> NodeSpec:
    """A respawning process that counts its starts in the file ``lives``, prints which one
    it is (``life``) to stdout and stderr, then runs ``then``."""
    code = ("import os, sys\n"
            f"with open({str(lives)!r}, 'a+') as f: f.write('x'); f.seek(0); life = len(f.read())\n"
            "print(f'life {life}', flush=True); sys.stderr.write(f'err {life}\\n')\n" + then)
    return NodeSpec(name=name, command=[sys.executable, "-c", code], respawn=True, **kwargs)


def test_a_respawning_node_killed_is_started_again_alone_and_keeps_its_history(
        ros_isolation, tmp_path, fast_respawn):
    """Killed by SIGKILL in its first life, the finisher is restarted (one line says so)
    with its ``restart_with`` client, not the other node, and its exit 0 in the second life
    (once the client is back) ends the run as finished; its output files keep both lives."""
    client_lives = tmp_path / "client_lives"
    finisher = _lives("finisher", tmp_path / "lives",
                      "import time\n"
                      f"while not os.path.exists({str(client_lives)!r}): time.sleep(0.01)\n"
                      "if life == 1: os.kill(os.getpid(), 9)\n"
                      f"while len(open({str(client_lives)!r}).read()) < 2: time.sleep(0.01)\n",
                      on_exit="shutdown", restart_with=("client",))
    client = _lives("client", client_lives, "import signal; signal.pause()")
    steady = _python("steady", "import signal; print('up', flush=True); signal.pause()")
    echoed: list[str] = []
    with _launcher(ros_isolation, [steady, client, finisher], echo=echoed.append) as run:
        steady_pid = run.pid("steady")
        result = run.run(timeout=30)
        assert run.pid("steady") == steady_pid
    assert result.ok and "'finisher' finished" in result.message, result.message
    restarted = "[launcher] 'finisher' exited with -9 (SIGKILL); restarted (1 of 3)"
    assert restarted in echoed and "[launcher] 'client' restarted with 'finisher'" in echoed
    assert run.stdout("finisher") == "life 1\nlife 2\n"
    assert run.stderr("finisher") == f"err 1\n{restarted}\nerr 2\n"
    assert "[launcher] 'client' restarted with 'finisher'\n" in run.stderr("client")


def test_a_node_dying_more_often_than_the_limit_ends_the_run(ros_isolation, tmp_path,
                                                              fast_respawn):
    from lightplace_ros.launcher import MAX_RESPAWNS
    lives = tmp_path / "lives"
    result = _launcher(ros_isolation, [_lives("crasher", lives, "sys.exit(3)")]).run(timeout=30)
    assert not result.ok and result.failed_node == "crasher"
    assert (f"'crasher' exited with code 3 (restarted {MAX_RESPAWNS} times within 10 min)"
            in result.message), result.message
    assert len(lives.read_text()) == MAX_RESPAWNS + 1
    assert result.stderr_tail.endswith(f"err {MAX_RESPAWNS + 1}")


def test_restart_with_names_nodes_of_the_graph():
    with pytest.raises(GraphError, match="restart_with must list nodes of the graph"):
        load_graph([{"name": "a", "module": "m", "restart_with": ["b"]}])


@pytest.mark.parametrize("key, value, message", [
    ("restart_with", 3, "restart_with must list nodes of the graph other than itself, got 3"),
    ("restart_with", "b", "restart_with must list nodes of the graph other than itself, got 'b'"),
    ("restart_with", ["a"], "restart_with must list nodes of the graph other than itself"),
    ("restart_with", [["b"]], "restart_with must list nodes of the graph other than itself"),
    ("respawn", "yes", "respawn must be true or false, not 'yes'"),
    ("respawn", 1, "respawn must be true or false, not 1"),
])
def test_a_graph_file_with_a_bad_respawn_key_is_one_line(tmp_path, key, value, message):
    """``respawn`` and ``restart_with`` from YAML: accepted as NodeSpec fields, a bad value is
    a GraphError naming the node (one line, exit 2 at the CLI), never a TypeError."""
    graph = tmp_path / "graph.yaml"
    graph.write_text(yaml.safe_dump({"nodes": [{"name": "a", "module": "m", key: value},
                                               {"name": "b", "module": "m"}]}))
    with pytest.raises(GraphError) as raised:
        load_graph(graph)
    assert str(raised.value).startswith("node 'a': " + message)
    good = tmp_path / "good.yaml"
    good.write_text("nodes:\n  - {name: a, module: m, respawn: true, restart_with: [b]}\n"
                    "  - {name: b, module: m}\n")
    assert [(s.respawn, list(s.restart_with)) for s in load_graph(good)] == [(True, ["b"]),
                                                                           (False, [])]


@pytest.mark.parametrize("code", [2, 0])
def test_a_deliberate_exit_of_a_respawning_node_ends_the_run(ros_isolation, tmp_path,
                                                             fast_respawn, code):
    """Exit 2 (a bad parameter: it would fail again) and exit 0 are not respawned."""
    lives = tmp_path / "lives"
    result = _launcher(ros_isolation, [_lives("refuser", lives, f"sys.exit({code})")]).run(
        timeout=30)
    assert not result.ok and result.failed_node == "refuser"
    assert f"'refuser' exited with code {code} while" in result.message
    assert len(lives.read_text()) == 1


def test_ros2_launch_rules_let_a_respawned_node_restart_up_to_the_limit():
    """launch_rules under ros2 launch (launch restarts the node itself): each death of a
    respawned node is logged as a restart, the one after MAX_RESPAWNS fails the launch, and
    exit 2 fails at once."""
    pytest.importorskip("launch.actions", reason="needs the launch package of a full ROS install")
    from types import SimpleNamespace

    from launch import LaunchContext
    from launch.actions import LogInfo, OpaqueFunction

    from lightplace_ros.launch_rules import NodeExited, _on_exit
    from lightplace_ros.launcher import MAX_RESPAWNS
    context = LaunchContext()
    died = SimpleNamespace(returncode=-9, process_name="light_sensor-4")
    restarts: list = []
    for n in range(1, MAX_RESPAWNS + 1):
        (action,) = _on_exit(died, context, False, None, restarts)
        assert isinstance(action, LogInfo)
        assert action.msg[0].text == (f"[launcher] 'light_sensor-4' exited with -9 (SIGKILL); "
                                      f"restarted ({n} of {MAX_RESPAWNS})")
    (action,) = _on_exit(died, context, False, None, restarts)
    with pytest.raises(NodeExited, match=f"with code -9 \\(restarted {MAX_RESPAWNS} times\\)"):
        action.execute(context)
    from launch.actions import EmitEvent
    log, kill = _on_exit(died, context, False, None, [], [object()])   # with a goal client
    assert isinstance(log, LogInfo) and isinstance(kill, EmitEvent)
    refused = SimpleNamespace(returncode=2, process_name="serial_lux-3")
    (action,) = _on_exit(refused, context, False, None, [])
    assert isinstance(action, OpaqueFunction)
    with pytest.raises(NodeExited, match="with code 2 while"):
        action.execute(context)
