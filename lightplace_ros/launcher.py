"""Process launcher for pip installs (no ros2 launch there): one process per node, isolated.

A graph is a list of :class:`NodeSpec` (plain data; :func:`load_graph` reads the same from
YAML). :class:`Launcher` starts every node with the environment of
:func:`lightplace_ros.ros_env.isolated_env` (own domain id, localhost discovery, own log dir,
fast-discovery profile), keeps each node's stdout/stderr in ``<run_dir>/<name>.{out,err}``,
and stops the graph with SIGINT, then SIGTERM, then SIGKILL. Any node that exits while the
graph should be running ends the run as a failure naming that node; a node marked
``on_exit="shutdown"`` ends it successfully when it exits with code 0. A node marked
``respawn=True`` that dies (a signal, a crash: any exit but 0 and 2, a deliberate refusal
that would only come again) is started again alone after ``RESPAWN_DELAY_S``, with the same
argv and environment, its output appended to the same files; the launcher says so in one
line (through ``echo``, else on stderr, and in the node's ``.err``). Its
``MAX_RESPAWNS + 1``-th death within ``RESPAWN_WINDOW_S`` ends the run as a failure. The nodes
it names in ``restart_with`` (the clients of its action servers: a goal it had accepted dies
with it, and its result never comes) are killed and started again with it.

No rclpy import here: the launcher only manages processes.

Example::

    with Launcher(load_graph("launch/smoke.yaml")) as run:
        run.wait_for(lambda: "applied" in run.stdout("listener"), timeout=30)
    print(run.result.message)
"""
from __future__ import annotations

import ctypes
import json
import math
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from lightplace_ros import ros_env

ON_EXIT = ("fail", "shutdown")
#: a respawning node is started again this long after it died ...
RESPAWN_DELAY_S = 1.0
#: ... at most this many times within RESPAWN_WINDOW_S; the next death ends the run
MAX_RESPAWNS = 3
RESPAWN_WINDOW_S = 600.0
#: exit codes never respawned: 0 (the node ended by itself) and 2 (a bad parameter or setup)
NOT_RESPAWNED = (0, 2)
_PR_SET_PDEATHSIG = 1


class GraphError(ValueError):
    """A graph description is malformed (unknown key, missing command, bad value)."""


class NodeFailed(RuntimeError):
    """A node exited while the graph was expected to run; ``result`` has the details."""

    def __init__(self, result: "RunResult"):
        super().__init__(result.message)
        self.result = result


@dataclass(frozen=True)
class NodeSpec:
    """One node process. ``command`` is its argv (a console script, or any program);
    ``module`` instead runs ``<this python> -m module``. ROS arguments are appended after
    ``--ros-args``: node name, params file, single parameters and remaps. ``on_exit``: what
    an exit 0 does (``fail`` the run or ``shutdown`` it as finished); ``respawn``: whether a
    death (any other exit but 2) restarts the node alone instead of failing the run, together
    with the nodes named in ``restart_with``."""
    name: str
    command: Sequence[str] = ()
    module: str | None = None
    params_file: str | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    remaps: Mapping[str, str] = field(default_factory=dict)
    env: Mapping[str, str] = field(default_factory=dict)
    on_exit: str = "fail"
    respawn: bool = False
    restart_with: Sequence[str] = ()

    def __post_init__(self) -> None:
        if not self.name or not self.name.isascii() or not self.name.replace("_", "a").isalnum():
            raise GraphError(f"node name {self.name!r} must be letters, digits and '_' (ASCII "
                             f"only: a ROS name)")
        if bool(self.command) == bool(self.module):
            raise GraphError(f"node {self.name!r}: give exactly one of 'command' or 'module'")
        for key in ("parameters", "remaps", "env"):
            if not isinstance(getattr(self, key), Mapping):
                raise GraphError(f"node {self.name!r}: {key} must be a mapping of name: value, "
                                 f"got {getattr(self, key)!r}")
        self._check_texts()
        if self.params_file is not None:
            from lightplace_ros.core.params import read_yaml
            try:
                read_yaml(self.params_file)
            except ValueError as exc:
                raise GraphError(f"node {self.name!r}: params_file {exc}") from None
        if self.on_exit not in ON_EXIT:
            raise GraphError(f"node {self.name!r}: on_exit must be one of {ON_EXIT}, "
                             f"not {self.on_exit!r}")
        if not isinstance(self.respawn, bool):
            raise GraphError(f"node {self.name!r}: respawn must be true or false, "
                             f"not {self.respawn!r}")

    def _check_texts(self) -> None:
        """GraphError unless what becomes argv and environment is text: a module name, the
        command's words, remaps, env values (``env: {N: 1}`` must be ``{N: '1'}``) and
        parameters of a ROS type (no mappings)."""
        def text(what: str, value) -> None:
            if not isinstance(value, str) or "\0" in value:
                raise GraphError(f"node {self.name!r}: {what} must be a string, got {value!r}"
                                 + (" (quote it)" if isinstance(value, (int, float)) else ""))
        if self.module is not None:
            text("module", self.module)
        if isinstance(self.command, str):
            raise GraphError(f"node {self.name!r}: command must be a list of words or one string")
        for word in self.command:
            text("each word of command", word)
        for key in ("remaps", "env"):
            for name, value in getattr(self, key).items():
                text(f"the {key} key", name)
                text(f"{key} {name!r}", value)
        for name, value in self.parameters.items():
            text("a parameter name", name)
            if isinstance(value, Mapping) or value is None:
                raise GraphError(f"node {self.name!r}: parameter {name!r} must be a number, "
                                 f"string, boolean or list, got {value!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: Path | None = None) -> "NodeSpec":
        """Build from a mapping with the field names above; ``command`` may be a string
        (split like a shell would); a relative ``params_file`` is taken from ``base_dir``."""
        if not isinstance(data, Mapping):
            raise GraphError(f"a node must be a mapping of name, module|command, ...; got {data!r}")
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise GraphError(f"node {data.get('name')!r}: unknown keys {sorted(unknown)}; "
                             f"allowed: {', '.join(cls.__dataclass_fields__)}")
        if not isinstance(data.get("name"), str):
            raise GraphError(f"node {dict(data)!r}: needs a 'name' (letters, digits and '_')")
        values = dict(data)
        if isinstance(values.get("command"), str):
            try:
                values["command"] = shlex.split(values["command"])
            except ValueError as exc:   # an unbalanced quote
                raise GraphError(f"node {data.get('name')!r}: command {values['command']!r}: "
                                 f"{exc}") from None
        params_file = values.get("params_file")
        if params_file and base_dir is not None and not Path(params_file).is_absolute():
            values["params_file"] = str(base_dir / params_file)
        try:
            return cls(**values)
        except TypeError as exc:
            raise GraphError(f"node {data.get('name')!r}: {exc}") from None

    def argv(self) -> list[str]:
        """The full command line of this node's process."""
        argv = [sys.executable, "-m", self.module] if self.module else list(self.command)
        argv += ["--ros-args", "-r", f"__node:={self.name}"]
        if self.params_file:
            argv += ["--params-file", str(self.params_file)]
        for key, value in self.parameters.items():
            argv += ["-p", f"{key}:={_param_text(value)}"]
        for src, dst in self.remaps.items():
            argv += ["-r", f"{src}:={dst}"]
        return argv


def _param_text(value: Any) -> str:
    """A parameter value as ``-p name:=value`` expects it: YAML (1.1, rcl's libyaml) that
    reads back as the same type and value. Strings are double-quoted (a path with `` #`` or a
    string such as ``1e-05`` or ``true`` stays a string) and floats always carry a dot or an
    exponent with one (libyaml reads ``1e-05`` as a string)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_param_text(v) for v in value) + "]"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        mantissa, _, exponent = repr(value).partition("e")
        if "." not in mantissa:
            mantissa += ".0"
        return mantissa + (f"e{exponent}" if exponent else "")
    if isinstance(value, int):
        return str(value)
    return json.dumps(str(value))


def load_graph(source: str | Path | Mapping[str, Any] | Sequence[Any]) -> list[NodeSpec]:
    """Node specs from a YAML file (``nodes: [ {name: ..., module: ...}, ... ]``), from the
    same structure already loaded, or from a list of NodeSpec/mappings."""
    base_dir = None
    if isinstance(source, (str, Path)):
        from lightplace_ros.core.params import read_yaml
        path = Path(source)
        try:
            source = read_yaml(path)
        except ValueError as exc:
            raise GraphError(f"graph file {exc}") from None
        base_dir = path.resolve().parent
    if isinstance(source, Mapping):
        source = source.get("nodes")
    if not isinstance(source, Sequence) or not source:
        raise GraphError("a graph needs a non-empty list of nodes under 'nodes'")
    specs = [s if isinstance(s, NodeSpec) else NodeSpec.from_dict(s, base_dir) for s in source]
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise GraphError(f"node names must be unique, got {names}")
    for spec in specs:
        others = spec.restart_with
        if isinstance(others, (str, Mapping)) or not isinstance(others, Sequence) or \
                any(other not in names or other == spec.name for other in others):
            raise GraphError(f"node {spec.name!r}: restart_with must list nodes of the graph "
                             f"other than itself, got {others!r}")
    return specs


@dataclass
class RunResult:
    """How a run ended. ``failed_node`` is None when ``ok``; ``stderr_tail`` is the last
    lines the failed node wrote to stderr."""
    ok: bool
    message: str
    returncodes: dict[str, int | None]
    run_dir: Path
    duration_s: float
    failed_node: str | None = None
    stderr_tail: str = ""


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the launcher dies (even by SIGKILL), so no
    orphaned node keeps running. Linux ties this to the thread that started the child."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


class _Process:
    """A running node: its Popen and the threads copying its output to files (and echo)."""

    def __init__(self, spec: NodeSpec, env: dict[str, str], run_dir: Path,
                 echo: Callable[[str], None] | None, wake: threading.Event,
                 append: bool = False):
        self.spec, self.env, self.run_dir, self.echo, self.wake = spec, env, run_dir, echo, wake
        self.out_path = run_dir / f"{spec.name}.out"
        self.err_path = run_dir / f"{spec.name}.err"
        own_enclave = {ros_env.ENCLAVE_OVERRIDE_ENV: ros_env.enclave(spec.name)}
        self.popen = subprocess.Popen(
            spec.argv(), env={**env, **own_enclave, **spec.env}, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, process_group=0,
            preexec_fn=_die_with_parent)
        self.threads = [
            threading.Thread(target=self._copy, args=(stream, path, echo, wake,
                                                      "ab" if append else "wb"), daemon=True)
            for stream, path in ((self.popen.stdout, self.out_path),
                                 (self.popen.stderr, self.err_path))]
        for thread in self.threads:
            thread.start()

    def _copy(self, stream, path: Path, echo, wake: threading.Event, mode: str) -> None:
        with stream, open(path, mode) as sink:
            for line in stream:
                sink.write(line)
                sink.flush()
                if echo is not None:
                    echo(f"[{self.spec.name}] {line.decode(errors='replace').rstrip()}")
        wake.set()

    def again(self, note: str) -> "_Process":
        """The same node started again (same argv and environment), once this one's output
        is copied; ``note`` goes into its stderr file between the two."""
        for thread in self.threads:
            thread.join(timeout=2.0)
        with open(self.err_path, "a", encoding="utf-8") as err:
            err.write(note + "\n")
        return _Process(self.spec, self.env, self.run_dir, self.echo, self.wake, append=True)

    def signal(self, signum: int) -> None:
        if self.popen.poll() is None:
            try:
                self.popen.send_signal(signum)
            except ProcessLookupError:
                pass


class Launcher:
    """Start a node graph, watch it, stop it. Use as a context manager (stops on exit) or
    call :meth:`start`, then :meth:`run` / :meth:`wait_for`, then :meth:`stop`.

    ``domain_id`` defaults to a free-looking one (:func:`ros_env.pick_domain_id`);
    ``run_dir`` (logs, node outputs) defaults to a new temporary directory; ``echo``
    receives each output line prefixed by the node name (e.g. ``print``), or None;
    ``sigint_timeout``/``sigterm_timeout`` are the waits before escalating on stop."""

    def __init__(self, nodes: Sequence[NodeSpec], *, domain_id: int | None = None,
                 run_dir: str | Path | None = None, discovery_range: str = "LOCALHOST",
                 echo: Callable[[str], None] | None = None, sigint_timeout: float = 5.0,
                 sigterm_timeout: float = 2.0):
        self.nodes = load_graph(nodes)
        self.domain_id = ros_env.pick_domain_id() if domain_id is None else domain_id
        self.run_dir = Path(run_dir or tempfile.mkdtemp(prefix="lightplace_run_"))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.env = ros_env.isolated_env(self.run_dir, self.domain_id, discovery_range)
        self.echo = echo
        self.sigint_timeout = sigint_timeout
        self.sigterm_timeout = sigterm_timeout
        self.result: RunResult | None = None
        self._procs: dict[str, _Process] = {}
        self._respawns: dict[str, list[float]] = {}     # node -> when it was restarted
        #: node -> when to start it again, and why when it did not die by itself
        self._respawn_at: dict[str, tuple[float, str | None]] = {}
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._started = 0.0

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> "Launcher":
        """Start every node, in order. A node that cannot be started (e.g. no such
        program) stops the ones already running and raises NodeFailed; so does a signal
        (KeyboardInterrupt) half-way, which is raised again."""
        self._started = time.monotonic()
        for spec in self.nodes:
            env = ros_env.same_interpreter_env(self.env) if spec.module else self.env
            try:
                self._procs[spec.name] = _Process(spec, env, self.run_dir,
                                                  self._echo if self.echo else None, self._wake)
            except OSError as exc:
                raise NodeFailed(self._finish(False, f"node '{spec.name}' could not start: "
                                                     f"{exc}")) from None
            except BaseException:
                self.stop()   # a signal half-way: no node left running into a removed folder
                raise
        return self

    def __enter__(self) -> "Launcher":
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()

    def poll(self) -> RunResult | None:
        """Check the nodes once: start again a respawning node that died (once its delay is
        over). If the run has ended (a node failed, or a shutdown node finished), stop the
        others and return the result; otherwise None."""
        if self.result is not None:
            return self.result
        for name, proc in list(self._procs.items()):
            code = proc.popen.poll()
            if code is None:
                continue
            if name in self._respawn_at:
                if time.monotonic() >= self._respawn_at[name][0] and \
                        (failed := self._respawn(name, code)) is not None:
                    return failed
                continue
            if code == 0 and proc.spec.on_exit == "shutdown":
                return self._finish(True, f"node '{name}' finished; graph stopped")
            restarts = self._recent_respawns(name)
            if (proc.spec.respawn and code not in NOT_RESPAWNED and restarts < MAX_RESPAWNS
                    and not self._stopping.is_set()):
                self._schedule_respawn(name)
                continue
            again = (f" (restarted {restarts} times within {RESPAWN_WINDOW_S / 60:g} min)"
                     if restarts else "")
            return self._finish(False, f"node '{name}' exited with code {describe_exit(code)}"
                                       f"{again} while the graph was running; stopped the "
                                       f"other nodes", failed=name)
        return None

    def run(self, timeout: float | None = None) -> RunResult:
        """Wait until the run ends by itself (see :meth:`poll`), or ``timeout`` seconds
        (then stop it and report a failure). Starts the graph if needed."""
        if not self._procs:
            self.start()
        deadline = None if timeout is None else time.monotonic() + timeout
        while (result := self.poll()) is None:
            if deadline is not None and time.monotonic() >= deadline:
                return self._finish(False, f"graph still running after {timeout:g} s; "
                                           f"stopped it")
            self._pause()
        return result

    def wait_for(self, condition: Callable[[], bool], timeout: float) -> None:
        """Block until ``condition()`` is true. Raises NodeFailed if the run ends first
        (a node died), TimeoutError after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            result = self.poll()
            if result is not None and not result.ok:
                raise NodeFailed(result)
            if result is not None and not condition():
                raise TimeoutError(f"the run ended ({result.message}) before the condition "
                                   f"was met (run dir {self.run_dir})")
            if time.monotonic() >= deadline:
                raise TimeoutError(f"condition not met within {timeout:g} s "
                                   f"(run dir {self.run_dir})")
            self._pause()

    def stop(self) -> RunResult:
        """Stop every node still running: SIGINT, then SIGTERM after ``sigint_timeout``,
        then SIGKILL after ``sigterm_timeout``. Exits caused by the stop are not failures.
        Safe to call more than once."""
        self._terminate()
        if self.result is None:
            self.result = self._result(True, "graph stopped")
        return self.result

    def _echo(self, line: str) -> None:
        """Echo a node's line until the graph is being stopped: what nodes print while they
        are stopped (a node interrupted while still importing prints a KeyboardInterrupt
        traceback) is only in their output files."""
        if not self._stopping.is_set():
            self.echo(line)

    def _terminate(self) -> None:
        """Signal the live nodes with escalation and collect their output threads."""
        self._stopping.set()
        for signum, timeout in ((signal.SIGINT, self.sigint_timeout),
                                (signal.SIGTERM, self.sigterm_timeout),
                                (signal.SIGKILL, None)):
            alive = [p for p in self._procs.values() if p.popen.poll() is None]
            if not alive:
                break
            for proc in alive:
                proc.signal(signum)
            deadline = time.monotonic() + (timeout if timeout is not None else 5.0)
            for proc in alive:
                try:
                    proc.popen.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for proc in self._procs.values():
            for thread in proc.threads:
                thread.join(timeout=2.0)

    # -- inspection ------------------------------------------------------------------------
    def running(self) -> dict[str, bool]:
        """Node name -> whether its process is still alive."""
        return {name: p.popen.poll() is None for name, p in self._procs.items()}

    def stdout(self, name: str) -> str:
        """Everything node ``name`` has written to stdout so far."""
        return _read(self._procs[name].out_path)

    def stderr(self, name: str) -> str:
        """Everything node ``name`` has written to stderr so far."""
        return _read(self._procs[name].err_path)

    def pid(self, name: str) -> int:
        return self._procs[name].popen.pid

    def signal(self, name: str, signum: int = signal.SIGTERM) -> None:
        """Send ``signum`` to node ``name`` (e.g. to test how the graph copes with a loss)."""
        self._procs[name].signal(signum)

    # -- internals -------------------------------------------------------------------------
    def _recent_respawns(self, name: str) -> int:
        """How often ``name`` was restarted within the last RESPAWN_WINDOW_S."""
        since = time.monotonic() - RESPAWN_WINDOW_S
        self._respawns[name] = [t for t in self._respawns.get(name, []) if t >= since]
        return len(self._respawns[name])

    def _schedule_respawn(self, name: str) -> None:
        """Start ``name`` again after RESPAWN_DELAY_S, and kill its ``restart_with`` nodes
        to start them with it (not counted as their own restarts)."""
        at = time.monotonic() + RESPAWN_DELAY_S
        self._respawn_at[name] = (at, None)
        for other in self._procs[name].spec.restart_with:
            if other not in self._respawn_at and self._procs[other].popen.poll() is None:
                self._procs[other].signal(signal.SIGKILL)
                self._respawn_at[other] = (at, f"restarted with '{name}'")

    def _respawn(self, name: str, code: int) -> RunResult | None:
        """Start the dead node ``name`` again and say so in one line (None); the run's
        failure if it cannot start."""
        _, why = self._respawn_at.pop(name)
        if why is None:
            self._respawns[name].append(time.monotonic())
            why = f"exited with {describe_exit(code)}; restarted " \
                  f"({len(self._respawns[name])} of {MAX_RESPAWNS})"
        line = f"[launcher] '{name}' {why}"
        try:
            self._procs[name] = self._procs[name].again(line)
        except OSError as exc:
            return self._finish(False, f"node '{name}' could not start again: {exc}",
                                failed=name)
        if self.echo is not None:
            self.echo(line)
        else:
            print(line, file=sys.stderr, flush=True)
        return None

    def _pause(self) -> None:
        """Wait until some output stream closes, at most 50 ms (then poll again)."""
        self._wake.wait(0.05)
        self._wake.clear()

    def _finish(self, ok: bool, message: str, failed: str | None = None) -> RunResult:
        """Stop what still runs and record how the run ended (the first ending wins)."""
        self._terminate()
        if self.result is None:
            self.result = self._result(ok, message, failed)
        return self.result

    def _result(self, ok: bool, message: str, failed: str | None = None) -> RunResult:
        tail = ""
        if failed is not None:
            tail = "\n".join(self.stderr(failed).rstrip().splitlines()[-8:])
        return RunResult(ok=ok, message=message, failed_node=failed, stderr_tail=tail,
                         returncodes={n: p.popen.returncode for n, p in self._procs.items()},
                         run_dir=self.run_dir, duration_s=time.monotonic() - self._started)


def describe_exit(code: int) -> str:
    """``3`` or ``-11 (SIGSEGV)``."""
    if code < 0:
        try:
            return f"{code} ({signal.Signals(-code).name})"
        except ValueError:
            pass
    return str(code)


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return ""
