"""Shared helpers of the field tests (issue 8): a probe node, a pty sensor and a pty operator."""
from __future__ import annotations

import fcntl
import os
import pty
import subprocess
import termios
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from lightplace_ros.launcher import Launcher, NodeSpec

ROOT = Path(__file__).resolve().parents[1]
FIELD_PARAMS = ROOT / "params" / "field.yaml"
START_TIMEOUT = 60.0


class RosProbe:
    """The test's own rclpy node in its own context, spun on demand."""

    def __init__(self, name: str):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout: float, what: str, watch=()) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            for run in watch:
                if run.poll() is not None:
                    pytest.fail(f"graph ended while waiting for {what}: {run.result.message}\n"
                                f"{run.result.stderr_tail}")
            if time.monotonic() >= deadline:
                pytest.fail(f"{what} not met within {timeout:g} s")
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class PtySensor:
    """A pseudo-terminal standing in for the sensor's USB-serial port."""

    def __init__(self):
        self.master, slave = pty.openpty()
        self.device = os.ttyname(slave)
        self._slave = slave     # kept open so the device exists until the driver opens it

    def write(self, text: str) -> None:
        os.write(self.master, text.encode())

    def unplug(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.master = self._slave = -1


def _own_terminal() -> None:
    """In the child: a new session whose controlling terminal is its stdin (the pty), so that
    a typed Ctrl-C reaches it as SIGINT, as in a real terminal."""
    os.setsid()
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class PtyOperator:
    """The operator prompt in a pseudo-terminal that is its controlling terminal; wait on
    ``count``, then ``send``. ``command``: a node spec (``lightplace_ros.operator_prompt``) or
    a command line (``lightplace operator ...``)."""

    def __init__(self, command: NodeSpec | list[str], env: dict, log_dir: Path):
        master, slave = pty.openpty()
        self.master = master
        log_dir.mkdir(parents=True, exist_ok=True)
        self.stderr_path = log_dir / "operator.stderr"
        self._stderr = open(self.stderr_path, "w")
        argv = command.argv() if isinstance(command, NodeSpec) else command
        self.proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=self._stderr,
                                     env=env, close_fds=True, preexec_fn=_own_terminal)
        os.close(slave)
        self.output = ""
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            with self._lock:
                self.output += data.decode(errors="replace")

    def count(self, text: str) -> int:
        with self._lock:
            return self.output.count(text)

    def send(self, line: str) -> None:
        os.write(self.master, (line + "\n").encode())

    def type(self, keys: str) -> None:
        """Keys without Enter (``"\x03"`` is Ctrl-C)."""
        os.write(self.master, keys.encode())

    def stderr(self) -> str:
        return self.stderr_path.read_text()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._stderr.close()
        try:
            os.close(self.master)
        except OSError:
            pass


def send_goal(p: RosProbe, client, goal, watch=(), feedback=None):
    """Send an action goal, wait until the server accepted it; the goal handle."""
    p.spin_until(client.server_is_ready, START_TIMEOUT, "action server", watch)
    # Not a result wait: "ready" means this client has matched the server, not yet the server
    # this client; a goal sent in that gap had its acceptance lost once on CI (2 loaded cores).
    settle = time.monotonic() + 0.5
    p.spin_until(lambda: time.monotonic() >= settle, 1.0, "discovery to settle", watch)
    future = client.send_goal_async(goal, feedback_callback=feedback)
    p.spin_until(future.done, 10.0, "goal accepted", watch)
    assert future.result().accepted
    return future.result()


def goal_outcome(p: RosProbe, handle, timeout: float, what: str, watch=()):
    """Wait for a goal's end; its status and result."""
    future = handle.get_result_async()
    p.spin_until(future.done, timeout, what, watch)
    return future.result().status, future.result().result


def launcher(iso, specs, subdir: str) -> Launcher:
    return Launcher(specs, domain_id=iso.domain_id, run_dir=iso.run_dir / subdir)


def field_params(directory: Path, **nodes: dict) -> str:
    """params/field.yaml with per-node overrides (``**{"/**": {...}, "light_sensor": {...}}``),
    written to ``directory``."""
    import yaml
    data = yaml.safe_load(FIELD_PARAMS.read_text())
    for node, values in nodes.items():
        data.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(values)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"field_{len(list(directory.glob('field_*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


SENSOR_A = 3070.811  # params/field.yaml's sensor_intensity_constant


@dataclass
class FieldRun:
    """What a field mission run showed: the topics' messages, each configuration as the prompt
    showed it (every light, ``requested``), the placer's log and the prompt's output."""
    reports: dict = field(default_factory=dict)
    configs: dict = field(default_factory=dict)
    beliefs: list = field(default_factory=list)
    measurements: list = field(default_factory=list)
    requested: dict = field(default_factory=dict)
    readings_written: int = 0
    stderr: dict = field(default_factory=dict)
    operator_output: str = ""


def run_field_mission(iso, steps: int, move_first_light: bool, timeout: float,
                      **node_params: dict) -> FieldRun:
    """A field-configured mission end to end, headless: Kobuki stand-in + Turtlebot bridge, the
    serial lux driver reading a pty the test writes (the light the stand-in's position would see,
    in sensor units), buffered ingestion, belief, planner, placer and a scripted operator on a
    pty who confirms every configuration (after moving light 1 by 0.1 m along x with
    ``move_first_light``). ``node_params``: more params-file entries per node."""
    from nav_msgs.msg import Odometry
    from lightplace_msgs.msg import BeliefState, LightConfiguration, Measurement, StepReport

    from lightplace_ros import conversions
    from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT, make_scenario
    from lightplace_ros.core.mission import SimulatedEnvironment
    from lightplace_ros.nodes.qos import BELIEF, HISTORY
    import numpy as np

    scenario = make_scenario("field", 1, 0)
    world = scenario.world
    sensor = PtySensor()
    entries = {"/**": {"steps": steps}, "serial_lux": {"device": sensor.device},
               "light_sensor": {"buffer_size": 5},
               "turtlebot_bridge": {"max_linear": 0.5, "max_angular": 2.0},
               "operator": {"response_timeout": 60.0}}
    for node, values in node_params.items():
        entries[node] = {**entries.get(node, {}), **values}
    params = field_params(iso.run_dir.parent, **entries)
    x0, y0 = world.cell_centres[scenario.start_cell]
    specs = [NodeSpec(name="kobuki", module="lightplace_ros.nodes.kobuki_standin_node",
                      parameters={"x": float(x0), "y": float(y0)})]
    specs += [NodeSpec(name=name, module=f"lightplace_ros.nodes.{module}", params_file=params)
              for name, module in (("turtlebot_bridge", "turtlebot_bridge_node"),
                                   ("serial_lux", "serial_lux_node"),
                                   ("light_sensor", "light_sensor_node"),
                                   ("belief", "belief_node"), ("planner", "planner_node"),
                                   ("placer", "placer_node"))]
    operator = PtyOperator(NodeSpec(name="operator", module="lightplace_ros.operator_prompt",
                                    params_file=params), iso.env, iso.run_dir)
    seen = FieldRun()
    stop = threading.Event()

    def script() -> None:
        answered = 0
        while not stop.wait(0.05):
            if operator.count("confirm configuration") > 2 * answered:
                text = operator.output.split("=== configuration ")[-1]
                config_id = int(text.split()[0])
                lines = [l for l in text.splitlines() if l.strip().startswith("light ")]
                shown = np.array([[float(l.split(f"{axis} = ")[1].split()[0]) for axis in "xy"]
                                  for l in lines])
                seen.requested[config_id] = shown
                if move_first_light:
                    operator.send(f"m 1 {shown[0][0] + 0.1:.2f} {shown[0][1]:.2f}")
                else:
                    operator.send("")         # an empty answer redraws the prompt
                while operator.count("confirm configuration") < 2 * answered + 2 and \
                        not stop.wait(0.05):
                    pass
                operator.send(f"y {config_id}")
                answered += 1

    env = SimulatedEnvironment(scenario, 0.0, np.random.default_rng(0))
    odom: list = []
    thread = threading.Thread(target=script, daemon=True)
    thread.start()
    try:
        with launcher(iso, specs, "mission") as run:
            p = RosProbe("probe_field")
            try:
                def on_config(msg):
                    seen.configs[msg.config_id] = msg
                    env.apply_configuration(conversions.configuration_from_msg(msg))

                def write_reading():
                    """The 'sensor': light at the stand-in's cell, in sensor units, 50 Hz."""
                    if not odom or env.true_total is None:
                        return
                    pos = odom[-1].pose.pose.position
                    cell = world.nearest_cell((pos.x, pos.y))
                    if world.free_index[cell] < 0:
                        return
                    value = env.true_total[world.free_index[cell]] * SENSOR_A / INTENSITY_CONSTANT
                    sensor.write(f"{value:.3f}\n")
                    seen.readings_written += 1

                p.node.create_subscription(StepReport, "step_report",
                                           lambda m: seen.reports.__setitem__(m.step, m), HISTORY)
                p.node.create_subscription(LightConfiguration, "light_configuration", on_config,
                                           HISTORY)
                p.node.create_subscription(BeliefState, "belief", seen.beliefs.append, BELIEF)
                p.node.create_subscription(Measurement, "measurement", seen.measurements.append,
                                           HISTORY)
                p.node.create_subscription(Odometry, "odom", odom.append, 10)
                p.node.create_timer(0.02, write_reading)
                p.spin_until(lambda: steps in seen.reports, timeout, f"step report {steps}",
                             [run])
                p.spin_until(lambda: "mission complete" in run.stderr("placer"), 30.0,
                             "the placer's summary", [run])
            finally:
                p.close()
            seen.stderr = {spec.name: run.stderr(spec.name) for spec in specs}
    finally:
        stop.set()
        operator.close()
        seen.operator_output = operator.output
    return seen
