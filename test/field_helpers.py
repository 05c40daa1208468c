"""Shared helpers of the field tests (issue 8): a probe node, a pty sensor and a pty operator."""
from __future__ import annotations

import fcntl
import os
import pty
import subprocess
import termios
import threading
import time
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
