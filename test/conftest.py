"""Shared fixtures: per-test ROS isolation and Fast DDS shared-memory hygiene; the test tiers.

Nothing here imports rclpy, so the pure-core tests pay nothing for it.

Tiers (docs/testing.md): a test that needs over 60 s carries ``@pytest.mark.slow(reason=...)``;
a test that starts node processes is marked ``graph`` (here, for every test that uses the
``ros_isolation`` or ``ray_head`` fixture; by hand for one that starts them through a command,
e.g. ``lightplace graph`` in a subprocess); the quick tier
(``scripts/test.sh --quick``: ``-m "not slow and (not graph or quick)"``) leaves both out, except
the few graph tests marked ``quick``. A slow marker without its reason is a collection error; a
test that took over 60 s without the marker is named at the end of the run (a note, not a
failure: a loaded machine stretches every test).
"""
from __future__ import annotations

import json
import os
import resource
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from lightplace_ros import ros_env

#: the reference-points cache (core/evaluation_cache.py) of test runs: shared by both test
#: processes and kept between runs (its file names hash the code), not the user's ~/.cache
os.environ.setdefault("LIGHTPLACE_CACHE_DIR",
                      str(Path(__file__).resolve().parents[1] / ".venv" / "lightplace-cache"))
# a test run started with Ctrl-C ignored (a shell's background job: `scripts/test.sh &`) passes
# that on to every program a test starts, and the tests stop programs with Ctrl-C: give it
# back its default action here, so they inherit that
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@dataclass
class RosTestEnv:
    """The isolation one test runs under: give ``domain_id``/``run_dir`` to a Launcher."""
    domain_id: int
    run_dir: Path
    env: dict[str, str]


@pytest.fixture(scope="session", autouse=True)
def _fastdds_shm_hygiene():
    """Remove unused Fast DDS segments before and after the session (killed participants
    leave them behind and they slow later discovery); segments in use are never touched."""
    ros_env.clean_fastdds_shm()
    yield
    ros_env.clean_fastdds_shm(min_age_s=1.0)


@pytest.fixture(scope="session")
def reference_mission():
    """``reference_mission(settings)``: the in-process mission's JSON (no timings) for these
    MissionSettings, computed once per session however many tests compare a graph run to it
    (a copy each time, so a test may change what it gets)."""
    import copy
    runs: dict[str, dict] = {}

    def reference(settings) -> dict:
        key = repr(settings)
        if key not in runs:
            from lightplace_ros.core.mission import run_mission
            runs[key] = run_mission(settings).to_json_dict(timings=False)
        return copy.deepcopy(runs[key])
    return reference


@pytest.fixture
def ros_isolation(tmp_path, monkeypatch) -> RosTestEnv:
    """A fresh domain id, localhost-only discovery and a log dir in this test's tmp dir,
    also applied to this process's environment (for rclpy used in the test itself)."""
    domain_id = ros_env.pick_domain_id()
    run_dir = tmp_path / "run"
    env = ros_env.isolated_env(run_dir, domain_id)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR",
                "FASTRTPS_DEFAULT_PROFILES_FILE", "RMW_IMPLEMENTATION"):
        monkeypatch.setenv(key, env[key])
    return RosTestEnv(domain_id=domain_id, run_dir=run_dir, env=env)


#: a test needing more than this (setup, call and teardown, in s) belongs in the slow tier
SLOW_S = 60.0
_unmarked_slow: list[tuple[str, float]] = []
_durations: dict[str, float] = {}


#: a test using one of these starts node processes (or a Ray instance): marked ``graph``
GRAPH_FIXTURES = ("ros_isolation", "ray_head")


#: expensive module fixtures: the tests of a module that use one run in one test process
#: (``xdist_group``, with scripts/test.sh's ``--dist loadgroup``), so it is built once
SHARED_MODULE_FIXTURES = ("outcomes", "uninterrupted", "workspace", "ray_head", "refs")


@pytest.hookimpl(tryfirst=True)      # before ``-m`` selects on the markers
def pytest_collection_modifyitems(config, items):
    for item in items:
        shared = [f for f in SHARED_MODULE_FIXTURES if f in getattr(item, "fixturenames", ())]
        if shared and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(f"{item.module.__name__}.{shared[0]}"))
        if set(GRAPH_FIXTURES) & set(getattr(item, "fixturenames", ())) and \
                item.get_closest_marker("graph") is None:
            item.add_marker(pytest.mark.graph)
        for mark in item.iter_markers("slow"):
            if not (mark.kwargs.get("reason") or mark.args):
                raise pytest.UsageError(f"{item.nodeid}: @pytest.mark.slow needs its reason "
                                        "(@pytest.mark.slow(reason=\"...\"))")


#: ``LIGHTPLACE_TEST_COSTS=FILE``: one JSON line per test (wall time, and the CPU time of
#: this process and of the child processes it reaped, setup to teardown), to find where a
#: run's time goes: ``scripts/test_costs.py FILE`` tabulates it (docs/testing.md)
COSTS_FILE = os.environ.get("LIGHTPLACE_TEST_COSTS")


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not COSTS_FILE:
        yield
        return
    wall0, cpu0 = time.monotonic(), _cpu_s()
    yield
    line = {"test": item.nodeid, "wall_s": round(time.monotonic() - wall0, 3),
            "cpu_s": round(_cpu_s() - cpu0, 3),
            "worker": os.environ.get("PYTEST_XDIST_WORKER", "")}
    with open(COSTS_FILE, "a", encoding="utf-8") as out:
        out.write(json.dumps(line) + "\n")


def pytest_runtest_logreport(report):
    _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration
    if report.when == "teardown" and _durations[report.nodeid] > SLOW_S \
            and "slow" not in report.keywords:
        _unmarked_slow.append((report.nodeid, _durations[report.nodeid]))


def pytest_terminal_summary(terminalreporter):
    if _unmarked_slow:
        terminalreporter.section(f"over {SLOW_S:g} s without @pytest.mark.slow")
        for nodeid, seconds in sorted(_unmarked_slow, key=lambda t: -t[1]):
            terminalreporter.write_line(f"{seconds:7.1f} s  {nodeid}")
