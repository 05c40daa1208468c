"""Helpers of the rehearsal tests: run ``lightplace rehearse`` as a user would, kill all of it
with SIGKILL at a moment named by a log line, and read back what a run folder holds."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIGHTPLACE = [sys.executable, "-m", "lightplace_ros.cli"]
#: every rehearsal started, so a failed test leaves none running (``kill_leftovers``)
_STARTED: list = []


@dataclass
class Rehearsal:
    """One ``lightplace rehearse`` process and the run folder it made."""
    proc: subprocess.Popen
    runs_dir: Path
    stdout_path: Path
    stderr_path: Path
    start: int = 1          # which start of its run folder this is (logs/start_N)

    @property
    def folder(self) -> Path | None:
        folders = sorted(p for p in self.runs_dir.iterdir() if p.is_dir())
        return folders[0] if folders else None

    def log(self, node: str, this_start: bool = False) -> str:
        """Everything ``node`` wrote to stderr in every start of the run (``this_start``: in
        the newest start only)."""
        folder = self.folder
        if folder is None:
            return ""
        pattern = f"start_{self.start}/{node}.err" if this_start else f"start_*/{node}.err"
        return "".join(p.read_text(errors="replace")
                       for p in sorted((folder / "logs").glob(pattern)))

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            kill_all(self)
            pytest.fail(f"rehearsal still running after {timeout:g} s; logs in {self.folder}")

    def stdout(self) -> str:
        return self.stdout_path.read_text()

    def stderr(self) -> str:
        return self.stderr_path.read_text()


def start_rehearsal(iso, runs_dir: Path, *args: str, name: str = "rehearse") -> Rehearsal:
    """``lightplace rehearse --runs-dir runs_dir --domain-id <the test's> ARGS``."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    out, err = runs_dir.parent / f"{name}.out", runs_dir.parent / f"{name}.err"
    argv = [*LIGHTPLACE, "rehearse", "--runs-dir", str(runs_dir), "--domain-id",
            str(iso.domain_id), *args]
    # a resumed folder's next start is numbered after its bags, as field_graph numbers it
    start = 1 if "--resume" not in args else \
        len(list(Path(args[args.index("--resume") + 1]).glob("bag_*.mcap"))) + 1
    with open(out, "w") as stdout, open(err, "w") as stderr:
        proc = subprocess.Popen(argv, stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL,
                                env=iso.env, cwd=ROOT, start_new_session=True)
    run = Rehearsal(proc, runs_dir, out, err, start)
    _STARTED.append(run)
    return run


def kill_leftovers() -> None:
    """SIGKILL every rehearsal a test started and left running (it failed half-way)."""
    while _STARTED:
        run = _STARTED.pop()
        if run.proc.poll() is None:
            kill_all(run)


def wait_for_log(run: Rehearsal, node: str, pattern: str, timeout: float,
                 this_start: bool = False) -> re.Match:
    """Poll ``node``'s log (``this_start``: of the newest start only) until ``pattern``
    appears (the rehearsal must still run)."""
    deadline = time.monotonic() + timeout
    regex = re.compile(pattern, re.M)
    while (found := regex.search(run.log(node, this_start))) is None:
        if run.proc.poll() is not None:
            pytest.fail(f"rehearsal ended ({run.proc.returncode}) before {node} logged "
                        f"{pattern!r}:\n{run.stderr()[-3000:]}")
        if time.monotonic() >= deadline:
            pytest.fail(f"{node} did not log {pattern!r} within {timeout:g} s")
        time.sleep(0.02)
    return found


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def kill_all(run: Rehearsal) -> None:
    """SIGKILL the node processes, then the command itself: nothing gets to clean up."""
    proc = run.proc
    for child in _children(proc.pid):
        try:
            os.kill(child, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.kill()
    proc.wait()


def kill_node(run: Rehearsal, node: str) -> None:
    """SIGKILL one node process of a running rehearsal (its pid from /proc: its command
    line names its module)."""
    module = f"lightplace_ros.nodes.{node}"
    for child in _children(run.proc.pid):
        try:
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if module.encode() in cmdline:
            os.kill(child, signal.SIGKILL)
            return
    pytest.fail(f"no running process of {module}")


def bag_order(bag: Path) -> tuple[int, ...]:
    """Sort key of a run's bags, oldest first: bag_2.mcap < bag_2.1.mcap < bag_3.mcap."""
    return tuple(int(part) for part in bag.stem.split("_", 1)[1].split("."))


def bag_messages(folder: Path, *topics: str) -> dict[str, list]:
    """The messages of ``topics`` in the run's newest bag (bag_N.mcap per start, bag_N.K.mcap
    after the recorder's K-th restart in it), decoded, in log order."""
    from lightplace_ros.bag.decode import Decoder
    from lightplace_ros.bag.reader import BagContents, read_messages
    bag = max(folder.glob("bag_*.mcap"), key=bag_order)
    contents = BagContents()
    raw = sorted(read_messages(bag, topics=topics, contents=contents), key=lambda m: m.log_time_ns)
    decoder = Decoder(contents.schemas)
    out: dict[str, list] = {topic: [] for topic in topics}
    for m in raw:
        out[m.topic].append(decoder.decode(m.type_name, m.data))
    return out
