"""Shared fixtures: per-test ROS isolation and Fast DDS shared-memory hygiene.

Nothing here imports rclpy, so the pure-core tests pay nothing for it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from lightplace_ros import ros_env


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
