"""Robot laptop + workstation: the two halves of the simulated mission on two "hosts" (network
namespaces joined by a veth pair), each started by ``lightplace launch --discovery SUBNET``,
end exactly as ``lightplace mission`` (issue 15, point 3).

Needs root (sessions and CI run as root); skipped with the reason elsewhere. The addresses
(198.18.0.0/15, the range set aside for network tests) exist only inside the two namespaces
this test creates, and it deletes them (and so the veth pair) at the end. Fast DDS is limited
to UDP, so nothing crosses between the halves through shared memory: only over the veth.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.ros_env import strip_wheels_bootstrap

from oracle import assert_equals_mission

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[1]
HALVES = ("robot", "workstation")
STEPS = 6


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)


@pytest.fixture
def two_hosts():
    """Two network namespaces ``{half: name}`` joined by a veth pair with one address each."""
    if os.geteuid() != 0:
        pytest.skip("creating network namespaces needs root")
    if shutil.which("ip") is None:
        pytest.skip("the iproute2 'ip' command is not installed")
    tag = f"{os.getpid() % 100000}"
    names = {half: f"lp{half[0]}{tag}" for half in HALVES}   # also the veth ends' names
    created = []
    try:
        for half, name in names.items():
            made = _ip("netns", "add", name)
            if made.returncode != 0:
                pytest.skip(f"cannot create a network namespace: {made.stderr.strip()}")
            created.append(name)
        robot, workstation = names["robot"], names["workstation"]
        commands = [("link", "add", robot, "type", "veth", "peer", "name", workstation)]
        for i, (half, name) in enumerate(names.items(), start=1):
            commands += [("link", "set", name, "netns", name),
                         ("-n", name, "addr", "add", f"198.18.15.{i}/24", "dev", name),
                         ("-n", name, "link", "set", name, "up"),
                         ("-n", name, "link", "set", "lo", "up"),
                         # discovery is multicast: send it out of the veth
                         ("-n", name, "route", "add", "224.0.0.0/4", "dev", name)]
        for command in commands:
            done = _ip(*command)
            assert done.returncode == 0, f"ip {' '.join(command)}: {done.stderr}"
        yield names
    finally:
        for name in created:
            _ip("netns", "del", name)
        leftover = _ip("netns", "list").stdout
        assert not any(name in leftover for name in created), "network namespaces left behind"


def _packets(namespace: str) -> int:
    """Packets received on the namespace's veth end so far."""
    stats = json.loads(_ip("-n", namespace, "-s", "-j", "link", "show", namespace).stdout)
    return int(stats[0]["stats64"]["rx"]["packets"])


def test_robot_and_workstation_halves_equal_the_mission(two_hosts, tmp_path, ros_isolation):
    # the shipped graph files, next to a params file that differs only in the number of steps
    (tmp_path / "launch").mkdir()
    (tmp_path / "params").mkdir()
    for half in HALVES:
        shutil.copy(REPO / "launch" / f"sim_{half}.yaml", tmp_path / "launch")
    params = yaml.safe_load((REPO / "params" / "sim.yaml").read_text())
    values = params["/**"]["ros__parameters"]
    values["steps"] = STEPS
    (tmp_path / "params" / "sim.yaml").write_text(yaml.safe_dump(params))
    settings = MissionSettings(**{k: v for k, v in values.items() if not k.startswith("grid_")})

    env = strip_wheels_bootstrap(dict(os.environ))
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"   # no shared memory between the "hosts"
    procs = {}
    for half in HALVES:
        (tmp_path / half).mkdir()
        procs[half] = subprocess.Popen(
            ["ip", "netns", "exec", two_hosts[half], sys.executable, "-m", "lightplace_ros.cli",
             "launch", str(tmp_path / "launch" / f"sim_{half}.yaml"), "--discovery", "SUBNET",
             "--domain-id", str(ros_isolation.domain_id), "--run-dir", str(tmp_path / half / "run"),
             "--quiet", "--timeout", "240"],
            cwd=tmp_path / half, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        workstation_out, workstation_err = procs["workstation"].communicate(timeout=260)
        robot_alive = procs["robot"].poll() is None
        procs["robot"].send_signal(signal.SIGINT)       # the robot half runs until Ctrl-C
        robot_out, robot_err = procs["robot"].communicate(timeout=30)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert procs["workstation"].returncode == 0, workstation_out + workstation_err
    assert robot_alive and procs["robot"].returncode == 0, robot_out + robot_err
    assert _packets(two_hosts["robot"]) > 100 and _packets(two_hosts["workstation"]) > 100

    graph = json.loads((tmp_path / "workstation" / "mission_result.json").read_text())
    assert_equals_mission(graph, settings)
