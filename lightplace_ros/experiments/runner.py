"""Run missions on an engine, resumably: one code path, one results CSV, one progress bar.

``run_missions`` skips the runs already in the CSV, hands the rest to an ``Engine`` and appends
each row, in this (the driver) process, as the engine reports the run finished: a killed
experiment loses at most the runs in flight, and a restart skips the keys already there.
Engines: ``LocalEngine``, the default, runs spawned worker processes on this machine (fresh
interpreters; a script calling ``run_missions`` needs the ``if __name__ == "__main__":`` guard)
with single-threaded BLAS so that N workers use N cores and do not oversubscribe them;
``ray_engine.RayEngine`` runs Ray tasks on a cluster.
"""
from __future__ import annotations

import os
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Callable, Protocol

from lightplace_ros.core.evaluation import ReferencePoints, scenario_reference_points
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.experiments.results import ResultsFile, result_row, run_key

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass
class RunReport:
    executed: int = 0
    skipped: int = 0
    failures: list[tuple[str, str]] = field(default_factory=list)
    wall_seconds: float = 0.0


_REFERENCES: dict[tuple, ReferencePoints] = {}


def scenario_references(settings: MissionSettings) -> ReferencePoints:
    """The reference points of a run's scenario, computed once per worker process (they depend
    on the level, environment and regime only; runs of one world are adjacent in the queue)."""
    key = (settings.level, settings.env_seed, settings.regime)
    if key not in _REFERENCES:
        scenario = make_scenario(settings.level, settings.env_seed, settings.seed,
                                 settings.regime)
        _REFERENCES[key] = scenario_reference_points(scenario)
    return _REFERENCES[key]


def run_one(settings: MissionSettings) -> dict:
    """One mission -> its CSV row (module level so worker processes can unpickle it)."""
    return result_row(run_mission(settings), scenario_references(settings))


def worker_init() -> None:
    """Single-threaded BLAS in a worker process (of the local pool or a Ray worker)."""
    for name in _THREAD_VARS:
        os.environ[name] = "1"
    try:  # numpy may already be loaded by the spawned interpreter's imports
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:
        pass


def default_workers() -> int:
    return os.cpu_count() or 1


#: ``finished(settings, row)`` for a run that finished, ``finished(settings, error=text)`` for one
#: that raised; engines call it from the calling thread, once per run.
Finished = Callable[..., None]


class Engine(Protocol):
    """Where missions run. ``run`` returns when every run of ``todo`` has been reported to
    ``finished``; on KeyboardInterrupt it stops the runs in flight and re-raises; RuntimeError
    (one line) when it cannot run at all."""

    def describe(self) -> str: ...

    def run(self, todo: list[MissionSettings], finished: Finished, log) -> None: ...


class LocalEngine:
    """The default engine: ``workers`` spawned processes on this machine (in-process for one)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or default_workers()))

    def describe(self) -> str:
        return f"{self.workers} workers"

    def run(self, todo: list[MissionSettings], finished: Finished, log) -> None:
        if self.workers == 1 or len(todo) <= 1:
            for settings in todo:
                try:
                    finished(settings, run_one(settings))
                except Exception:  # noqa: BLE001 - a failed run is reported, the rest go on
                    finished(settings, error=traceback.format_exc())
        else:
            _run_pool(todo, self.workers, finished)


def run_missions(runs: list[MissionSettings], results: ResultsFile, workers: int | None = None,
                 progress: bool | None = None, log=None, engine: Engine | None = None) -> RunReport:
    """Run every mission of ``runs`` not yet in ``results`` on ``engine`` (default: a
    ``LocalEngine`` of ``workers``); append each as it finishes."""
    start = time.perf_counter()
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    engine = engine or LocalEngine(workers)
    done = results.load()
    todo, seen = [], set(done)
    for settings in runs:
        key = run_key(settings)
        if key not in seen:
            seen.add(key)
            todo.append(settings)
    report = RunReport(skipped=len(runs) - len(todo))
    bar = _progress_bar(len(todo), progress)

    def finished(settings, row=None, error=None):
        if error is None:
            results.append(row)
            report.executed += 1
        else:
            report.failures.append((run_key(settings), error))
            log(f"lightplace experiment: run failed ({run_key(settings)}):\n{error}")
        if bar is not None:
            bar.update(1)

    try:
        engine.run(todo, finished, log)
    finally:
        if bar is not None:
            bar.close()
    report.wall_seconds = time.perf_counter() - start
    return report


def _run_pool(todo, workers, finished) -> None:
    saved = {name: os.environ.get(name) for name in _THREAD_VARS}
    for name in _THREAD_VARS:  # inherited by the spawned workers before they import numpy
        os.environ[name] = "1"
    try:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                   initializer=worker_init)
        try:
            pending = {pool.submit(run_one, s): s for s in todo}
            while pending:
                ready, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in ready:
                    settings = pending.pop(future)
                    try:
                        row = future.result()
                    except BrokenProcessPool as exc:
                        # a worker died (killed, out of memory): every pending run fails alike
                        raise RuntimeError(f"a worker process died ({exc}); finished runs are "
                                           "in the CSV, re-run to resume") from None
                    except Exception:  # noqa: BLE001
                        finished(settings, error=traceback.format_exc())
                    else:
                        finished(settings, row)
        except BaseException:
            # interrupted (Ctrl-C, SIGTERM): drop the queue and stop the runs in flight; the
            # finished ones are already in the CSV
            processes = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            raise
        pool.shutdown(wait=True)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _progress_bar(total: int, progress: bool | None):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress or total == 0:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc="missions", unit="run", smoothing=0.05)
