"""The Ray engine of ``lightplace experiment --engine ray``: one Ray task per mission, on a running
cluster (``--address HOST:PORT``) or on a local Ray instance started for the sweep.

The driver (the ``lightplace experiment`` process) stays the only writer of the results CSV:
each task returns its row and ``runner.run_missions`` appends it, as for the local pool. Faults:
- a worker process or node that dies mid-mission: Ray runs the task again (``MAX_RETRIES``
  times); the dead attempt returned nothing, so the run is written once, by the attempt that
  finished;
- a mission that raises is not retried (the same settings raise again): it is reported as a
  failed run with the remote traceback, and the sweep goes on;
- Ctrl-C (or SIGTERM, SIGHUP): the outstanding tasks are cancelled (running ones by killing
  their worker), every row already appended stays, and a re-run resumes. ``ray.init`` installs
  signal handlers of its own (its C++ core worker's SIGTERM handler dumps a stack and aborts,
  exit 134), so the handlers in place before it (the CLI boundary's) are put back after it;
- a local Ray instance keeps its session (logs, sockets, spilled objects) in a temporary folder
  of its own, removed with the instance: nothing is left in ``/tmp/ray``. ``ray.shutdown()``
  signals the instance's processes but does not wait for all of them (under load a worker or
  the raylet was seen still alive after the sweep's exit line), so the engine then ends every
  process of the instance still alive, those naming that folder on their command line and
  their children before the shutdown (:func:`end_instance_processes`:
  SIGTERM, then SIGKILL), and waits until they are gone before it removes the folder.
Missions draw every seed from their settings, never from the worker, so a row is the same
whichever worker or host runs it. Needs the optional extra: ``scripts/bootstrap.sh ray``.
"""
from __future__ import annotations

import logging
import os
import shutil
import signal
import socket
import tempfile
import threading

from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.experiments import runner

#: attempts after the first for a task whose worker process or node died
MAX_RETRIES = 3
#: seconds ray.wait blocks before the driver looks at Ctrl-C again
WAIT_SECONDS = 1.0
#: seconds to wait for the head's port to answer (ray.init itself retries for minutes)
REACH_SECONDS = 10.0
#: signals whose handlers ray.init replaces and the engine puts back
KEPT_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


#: seconds the instance's processes get after SIGTERM, then after SIGKILL
END_GRACE_S = 5.0
END_KILL_S = 5.0


def _state(pid: int) -> bytes:
    """The process's state letter (``/proc/PID/stat``), b"" when there is no such process."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return b""


def _alive(pid: int) -> bool:
    return _state(pid) not in (b"", b"Z", b"X")   # a zombie has ended


def _identity(pid: int) -> tuple[int, int, bytes] | None:
    """(pid, parent pid, start time) of a live process, None when there is none."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        return pid, int(fields[1]), fields[19]
    except (OSError, IndexError, ValueError):
        return None


def instance_processes(temp_dir: str) -> set[tuple[int, bytes]]:
    """(pid, start time) of the local Ray instance's processes: those naming its session
    folder ``temp_dir`` on their command line (head, raylet, monitors) and every process below
    them (the workers, which retitle theirs ``ray::...``)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (ident := _identity(int(entry))) is not None:
            parents[ident[0]] = (ident[1], ident[2])
    below = frontier = set(_processes_naming(temp_dir)) & set(parents)
    while frontier:
        frontier = {pid for pid, (ppid, _) in parents.items() if ppid in frontier} - below
        below = below | frontier
    return {(pid, parents[pid][1]) for pid in below}


def _processes_naming(text: str) -> list[int]:
    """The live processes (not this one) whose command line contains ``text``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:         # ended meanwhile
            continue
        if text in cmdline and _alive(int(entry)):
            found.append(int(entry))
    return found


def _wait_gone(pids: list[int], seconds: float) -> list[int]:
    """Wait up to ``seconds`` for ``pids`` to end (reaping those that are this process's
    children); the ones still alive then."""
    import time
    deadline = time.monotonic() + seconds
    while True:
        for pid in pids:
            try:
                os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                pass
        alive = [pid for pid in pids if _alive(pid)]
        if not alive or time.monotonic() >= deadline:
            return alive
        time.sleep(0.05)


def end_instance_processes(temp_dir: str, started: set[tuple[int, bytes]] = frozenset()) -> int:
    """End every process of the local Ray instance whose session folder is ``temp_dir``: those
    naming it on their command line, and of ``started`` (:func:`instance_processes` before the
    shutdown) those still alive as the same process. SIGTERM, then
    SIGKILL for those alive after END_GRACE_S; returns once they are gone (or END_KILL_S
    later). How many were still there."""
    same = [pid for pid, start in started
            if (ident := _identity(pid)) is not None and ident[2] == start and _alive(pid)]
    found = pids = sorted(set(_processes_naming(temp_dir)) | set(same))
    for signum, wait in ((signal.SIGTERM, END_GRACE_S), (signal.SIGKILL, END_KILL_S)):
        for pid in pids:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                pass
        pids = _wait_gone(pids, wait)
        if not pids:
            break
    return len(found)


def _mission_task(settings: MissionSettings) -> dict:
    """One mission in a Ray worker -> its CSV row (single-threaded BLAS, like a local worker)."""
    runner.worker_init()
    return runner.run_one(settings)


class RayEngine:
    """Missions as Ray tasks of one CPU each on the cluster at ``address``; without an address,
    on a local Ray instance of ``workers`` CPUs (default: the cpu count) that lives as long as
    the sweep. ``task``: what a task runs on one item of ``todo`` (default: a mission -> its
    CSV row; the field study's: a rehearsal -> its row)."""

    def __init__(self, address: str | None = None, workers: int | None = None, task=None):
        try:
            import ray
        except ImportError:
            raise RuntimeError("--engine ray needs the optional Ray extra: scripts/bootstrap.sh "
                               "ray (or pip install -e '.[ray]')") from None
        self._ray = ray
        if address is not None:
            host, _, port = address.rpartition(":")
            if not host or not port.isdigit():
                raise RuntimeError(f"--address must be HOST:PORT (the head's `ray start --head "
                                   f"--port`), got {address!r}")
            self._head = (host, int(port))
        self.address = address
        self.workers = max(1, int(workers or runner.default_workers()))
        self._temp_dir: str | None = None
        self._task = task or _mission_task

    def describe(self) -> str:
        if self.address:
            return f"Ray cluster at {self.address}"
        return f"a local Ray instance of {self.workers} CPUs"

    def run(self, todo: list[MissionSettings], finished: runner.Finished, log) -> None:
        if not todo:
            return
        ray = self._ray
        try:
            self._connect()
            cpus = int(ray.cluster_resources().get("CPU", 0))
            nodes = sum(node["Alive"] for node in ray.nodes())
            log(f"lightplace experiment: {self.describe()}: {cpus} CPUs on {nodes} node(s)")
            task = ray.remote(self._task).options(num_cpus=1, max_retries=MAX_RETRIES,
                                                     retry_exceptions=False)
            pending = {task.remote(settings): settings for settings in todo}
            try:
                while pending:
                    ready, _ = ray.wait(list(pending), num_returns=1, timeout=WAIT_SECONDS)
                    for ref in ready:
                        settings = pending.pop(ref)
                        try:
                            row = ray.get(ref)
                        except ray.exceptions.RayTaskError as exc:   # the mission raised
                            finished(settings, error=str(exc))
                        except ray.exceptions.RayError as exc:       # retries used up, node lost
                            finished(settings, error=f"{type(exc).__name__}: {exc}")
                        else:
                            finished(settings, row)
            except BaseException:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise
        finally:
            # the instance's processes, taken before the shutdown ends the raylet: a worker
            # (its command line retitled ray::...) is a child of the raylet until then
            started = instance_processes(self._temp_dir) if self._temp_dir else set()
            ray.shutdown()
            if self._temp_dir:
                end_instance_processes(self._temp_dir, started)
                shutil.rmtree(self._temp_dir, ignore_errors=True)
                self._temp_dir = None

    def _connect(self) -> None:
        # a research tool does not report usage to Ray's servers unless the user asks for it
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if self.address:
            try:
                socket.create_connection(self._head, timeout=REACH_SECONDS).close()
            except OSError as exc:
                raise RuntimeError(f"cannot reach the Ray cluster at {self.address}: {exc}; is "
                                   "`ray start --head` running there?") from None
        main_thread = threading.current_thread() is threading.main_thread()
        handlers = {signum: signal.getsignal(signum) for signum in KEPT_SIGNALS} \
            if main_thread else {}
        try:
            if self.address:
                self._ray.init(address=self.address, logging_level=logging.WARNING)
            else:
                # where Ray would put /tmp/ray: $RAY_TMPDIR, else the temporary folder
                self._temp_dir = tempfile.mkdtemp(
                    prefix="lightplace-ray-", dir=os.environ.get("RAY_TMPDIR") or None)
                self._ray.init(address="local", num_cpus=self.workers, include_dashboard=False,
                               logging_level=logging.WARNING, _temp_dir=self._temp_dir)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {self.address}" if self.address else "a local Ray instance"
            raise RuntimeError(f"cannot connect to {where}: {str(exc).splitlines()[0]}") from None
        finally:
            for signum, handler in handlers.items():
                signal.signal(signum, handler)
