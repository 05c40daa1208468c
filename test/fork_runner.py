"""Run many ``lightplace`` command lines fast: each in a process forked from one that has
already imported what the commands import (numpy, scipy, gtsam, the CLI), instead of a new
interpreter that pays ~1 s of imports per case.

Started as ``python test/fork_runner.py`` (``run_in_forks``, by the bad-input tables of
test_bad_input.py and test_cli.py): reads one JSON list of cases
on stdin (``{"name", "argv", "env", "unset", "cwd", "timeout"}``), runs up to ``WORKERS`` at
a time, and writes one JSON list of outcomes on stdout (``{"name", "code", "stdout", "stderr",
"seconds", "cpu_seconds", "left_processes", "left_files"}``; ``cpu_seconds``: the case's own
CPU time, which a loaded machine does not stretch as it does the wall time). Each case runs in its own process group with
its own TMPDIR (``<cwd>/tmp``), so what it leaves behind (processes, temporary folders) is
found and removed after it. A case still running after its timeout is killed: code None.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: cases at a time (the machine has 2 CPUs, shared)
WORKERS = 3
#: what every command imports before it can fail (so a case costs a fork, not the imports)
PRELOAD = ("numpy", "scipy.linalg", "yaml", "mcap.stream_reader", "lightplace_ros.cli",
           "lightplace_ros.cli.mission", "lightplace_ros.core.light.scenario",
           "lightplace_ros.core.evaluation", "lightplace_ros.core.mission", "lightplace_ros.bag.rebuild",
           "lightplace_ros.launcher")


def _child(case: dict, out: Path, err: Path) -> None:
    """In the forked process: the case's environment, files and a fresh error boundary."""
    os.setpgid(0, 0)
    for name in case.get("unset", []):
        os.environ.pop(name, None)
    os.environ.update(case.get("env", {}))
    tmp = Path(case["cwd"]) / "tmp"
    os.environ["TMPDIR"] = str(tmp)
    tempfile.tempdir = None
    os.chdir(case["cwd"])
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.dup2(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 1)
    os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 2)
    sys.argv = ["lightplace", *case["argv"]]
    from lightplace_ros.cli import main
    code = 1
    try:
        code = main(case["argv"])
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code if isinstance(code, int) else 1)


def _left_processes(group: int) -> bool:
    try:
        os.killpg(group, 0)
    except ProcessLookupError:
        return False
    os.killpg(group, signal.SIGKILL)
    return True


def _left_files(tmp: Path) -> list[str]:
    """What the case left in its TMPDIR and in its current folder (the folder of ``tmp``:
    a relative path a command made there, e.g. a literal ``~``), removed."""
    own = {"case.out", "case.err", tmp.name}
    left = [p for p in tmp.iterdir()] + [p for p in tmp.parent.iterdir() if p.name not in own]
    for path in left:
        shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
    return sorted(str(p.relative_to(tmp.parent)) for p in left)


def run_cases(cases: list[dict]) -> list[dict]:
    running: dict[int, tuple[dict, float, Path]] = {}
    outcomes = []
    queue = list(cases)
    while queue or running:
        while queue and len(running) < WORKERS:
            case = queue.pop(0)
            folder = Path(case["cwd"])
            (folder / "tmp").mkdir(parents=True, exist_ok=True)
            out, err = folder / "case.out", folder / "case.err"
            pid = os.fork()
            if pid == 0:
                _child(case, out, err)
            running[pid] = (case, time.monotonic(), folder)
        for pid, (case, start, folder) in list(running.items()):
            done, status, usage = os.wait4(pid, os.WNOHANG)
            elapsed = time.monotonic() - start
            if not done and elapsed < case.get("timeout", 20.0):
                continue
            code = os.waitstatus_to_exitcode(status) if done else None
            if not done:
                os.killpg(pid, signal.SIGKILL)
                _, _, usage = os.wait4(pid, 0)
            del running[pid]
            outcomes.append({
                "name": case["name"], "code": code, "seconds": elapsed,
                "cpu_seconds": usage.ru_utime + usage.ru_stime,
                "stdout": (folder / "case.out").read_text(errors="replace"),
                "stderr": (folder / "case.err").read_text(errors="replace"),
                "left_processes": _left_processes(pid), "left_files": _left_files(folder / "tmp")})
        time.sleep(0.005)
    return outcomes


def run_in_forks(cases: list[dict], timeout: float = 540.0) -> dict[str, dict]:
    """The outcomes of ``cases`` by name, run by this runner in an interpreter of its own (so
    the test process keeps no state of the commands); RuntimeError if the runner fails."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, __file__], input=json.dumps(cases), text=True,
                          capture_output=True, env=env, timeout=timeout,
                          cwd=Path(__file__).parent)
    if proc.returncode != 0:
        raise RuntimeError(f"fork_runner failed ({proc.returncode}): {proc.stderr[-3000:]}")
    return {o["name"]: o for o in json.loads(proc.stdout)}


def main() -> None:
    import importlib
    for module in PRELOAD:
        importlib.import_module(module)
    cases = json.load(sys.stdin)
    json.dump(run_cases(cases), sys.stdout)


if __name__ == "__main__":
    main()
