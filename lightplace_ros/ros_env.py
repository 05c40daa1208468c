"""Per-run ROS 2 isolation: environment for child processes, domain ids, Fast DDS leftovers.

Pure standard library (no rclpy), so the launcher, the CLI and pytest's conftest can use it
without paying for, or being re-exec'ed by, the ROS wheels' bootstrapper.
"""
from __future__ import annotations

import os
import random
import socket
import sys
import time
from pathlib import Path
from typing import Mapping

from lightplace_ros.core.params import share_file

FAST_DISCOVERY_PROFILE = "params/fastdds_fast_discovery.xml"

#: Domain ids whose DDS ports stay clear of Linux's ephemeral range (ROS 2 docs); 0 is left
#: out so an isolated run never joins a default-domain graph on the same machine.
SAFE_DOMAIN_IDS = tuple(range(1, 102)) + tuple(range(215, 233))

#: Variables the ros-wheels bootstrapper sets when it re-execs a venv's interpreter.
_BOOTSTRAP_MARKER = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"

#: Variables that would widen or redirect discovery against the isolation we set up.
_DISCOVERY_OVERRIDES = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "FASTDDS_DEFAULT_PROFILES_FILE",
                        "ROS_DISCOVERY_SERVER")


#: a node process's CPUs (``run_node`` pins itself to them before rclpy starts a thread), as
#: a comma-separated list of CPU numbers; the graph launcher sets it per process
CPUS_ENV = "LIGHTPLACE_CPUS"
#: every lightplace node's SROS2 enclave is ENCLAVE_ROOT/<node name> (docs/sros2.md); the
#: launcher and the launch files pass it to every node, rcl uses it only with security enabled
ENCLAVE_ROOT = "/lightplace"
ENCLAVE_OVERRIDE_ENV = "ROS_SECURITY_ENCLAVE_OVERRIDE"


def enclave(node_name: str) -> str:
    """The SROS2 enclave of the node ``node_name`` (the generated policies name it the same)."""
    return f"{ENCLAVE_ROOT}/{node_name}"


def cpus_from_env(env: Mapping[str, str] | None = None) -> set[int] | None:
    """The CPUs ``CPUS_ENV`` names (None when it is unset or empty); raises ValueError with
    a one-line reason for a value that is not a list of CPUs this process may run on."""
    text = (os.environ if env is None else env).get(CPUS_ENV, "").strip()
    if not text:
        return None
    try:
        cpus = {int(part) for part in text.split(",")}
    except ValueError:
        raise ValueError(f"{CPUS_ENV}={text!r} is not a comma-separated list of CPU numbers") from None
    allowed = os.sched_getaffinity(0)
    if not cpus <= allowed:
        raise ValueError(f"{CPUS_ENV}={text!r}: this process may run only on CPUs "
                         f"{','.join(map(str, sorted(allowed)))}")
    return cpus


def _domain_looks_free(domain_id: int) -> bool:
    """True if the metatraffic unicast port of participant 0 in this domain can be bound
    (Fast DDS: 7400 + 250 * domain + 10); a bound port means some graph already uses it."""
    port = 7400 + 250 * domain_id + 10
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def pick_domain_id(rng: random.Random | None = None) -> int:
    """A ROS_DOMAIN_ID from SAFE_DOMAIN_IDS that no local graph seems to use. Random (seeded
    by pid and clock unless ``rng`` is given) so concurrent runs rarely collide."""
    rng = rng or random.Random(os.getpid() * 1_000_003 + time.monotonic_ns())
    candidates = list(SAFE_DOMAIN_IDS)
    rng.shuffle(candidates)
    for domain_id in candidates:
        if _domain_looks_free(domain_id):
            return domain_id
    return candidates[0]


def requested_domain_id(explicit: int | None = None,
                        environ: Mapping[str, str] | None = None) -> int:
    """The domain a run was asked for: ``explicit`` (``--domain-id``) if given, else
    ``ROS_DOMAIN_ID`` when set (the ROS convention), else a free-looking random one.
    ValueError naming the value when it is not an integer in 0..232."""
    environ = os.environ if environ is None else environ
    if explicit is None and environ.get("ROS_DOMAIN_ID", "").strip():
        explicit = _domain_from_env(environ)
    return pick_domain_id() if explicit is None else _checked_domain(explicit)


#: what ROS reads from the environment that this check covers, and the values it accepts
DISCOVERY_RANGES = ("OFF", "LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")
#: rmw libraries that are helpers of an implementation, not one
_RMW_HELPERS = ("rmw_dds_common", "rmw_fastrtps_shared_cpp", "rmw_implementation")


def _library_dirs(environ: Mapping[str, str]) -> list[Path]:
    """Where rmw_implementation looks for ``librmw_*.so``: the library path, this
    interpreter's prefix and every prefix on AMENT_PREFIX_PATH."""
    dirs = [Path(p) for p in environ.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "lib")
    dirs += [Path(p) / "lib" for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return dirs


def installed_rmw_implementations(environ: Mapping[str, str] | None = None) -> list[str]:
    """The RMW_IMPLEMENTATION values this machine can load (``librmw_<x>.so`` found)."""
    environ = os.environ if environ is None else environ
    found = set()
    for folder in _library_dirs(environ):
        for library in folder.glob("librmw_*.so"):
            name = library.name[len("lib"):-len(".so")]
            if not name.startswith(_RMW_HELPERS) and "__" not in name:
                found.add(name)
    return sorted(found)


def environment_problem(environ: Mapping[str, str] | None = None,
                        domain_from_flag: bool = False) -> str | None:
    """What in the environment would make ROS fail at start (a Fast DDS or rcutils dump, an
    internal error or exit 102 instead of one line), as one sentence; None when it is fine.
    ``domain_from_flag``: the run's domain comes from ``--domain-id``, not ROS_DOMAIN_ID."""
    environ = os.environ if environ is None else environ
    if not domain_from_flag and environ.get("ROS_DOMAIN_ID", "").strip():
        try:
            _checked_domain(_domain_from_env(environ))
        except ValueError as exc:
            return str(exc)
    rmw = environ.get("RMW_IMPLEMENTATION", "").strip()
    if rmw:
        installed = installed_rmw_implementations(environ)
        if rmw not in installed:
            return (f"RMW_IMPLEMENTATION={rmw!r} is not installed here (installed: "
                    f"{', '.join(installed) or 'none'}); unset it or choose one of those")
    discovery = environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip()
    if discovery and discovery not in DISCOVERY_RANGES:
        return (f"ROS_AUTOMATIC_DISCOVERY_RANGE={discovery!r} must be one of "
                f"{', '.join(DISCOVERY_RANGES)}")
    if not environ.get("HOME") and not (environ.get("ROS_LOG_DIR") or environ.get("ROS_HOME")):
        return "HOME is not set, and ROS needs it (or ROS_LOG_DIR) for its log folder; set HOME"
    return None


def _domain_from_env(environ: Mapping[str, str]) -> int:
    text = environ["ROS_DOMAIN_ID"].strip()
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID must be an integer in 0..232, not {text!r}") from None


def _checked_domain(domain_id: int) -> int:
    if not 0 <= domain_id <= 232:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..232, not {domain_id}")
    return domain_id


def strip_wheels_bootstrap(env: dict[str, str]) -> dict[str, str]:
    """Remove what the ros-wheels bootstrapper leaked into ``env``: its marker and the
    LD_LIBRARY_PATH entries of this interpreter's prefix. A child python (of this venv or
    another) then re-execs itself once with the library path of *its own* venv, instead of
    inheriting ours; the other LD_LIBRARY_PATH entries the user had are kept."""
    if env.pop(_BOOTSTRAP_MARKER, None) is None:
        return env
    prefix = os.path.realpath(sys.prefix) + os.sep
    kept = [part for part in env.get("LD_LIBRARY_PATH", "").split(os.pathsep)
            if part and not (os.path.realpath(part) + os.sep).startswith(prefix)]
    if kept:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(kept)
    else:
        env.pop("LD_LIBRARY_PATH", None)
    return env


def same_interpreter_env(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` for a child that runs this very interpreter (``sys.executable -m ...``): with
    the bootstrapper's marker and this process's library path, so the child does not re-exec
    and loads the same libraries in the same order. (The bootstrapper builds its path from a
    set, in random order: a re-exec'ed child could load a message package's libraries from the
    venv instead of from the colcon workspace sourced over it.)"""
    if _BOOTSTRAP_MARKER not in os.environ:
        return dict(env)
    return {**env, _BOOTSTRAP_MARKER: os.environ[_BOOTSTRAP_MARKER],
            "LD_LIBRARY_PATH": os.environ.get("LD_LIBRARY_PATH", "")}


def isolated_env(run_dir: Path | str, domain_id: int, discovery_range: str = "LOCALHOST",
                 base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for the processes of one run: its own domain, localhost-only discovery
    (unless ``discovery_range`` says SUBNET, e.g. on the robot), logs under ``run_dir``,
    the fast-discovery Fast DDS profile, the Fast DDS rmw and unbuffered Python output."""
    if discovery_range not in ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF"):
        raise ValueError(f"discovery_range must be LOCALHOST, SUBNET, SYSTEM_DEFAULT or OFF, "
                         f"not {discovery_range!r}")
    _checked_domain(domain_id)
    env = strip_wheels_bootstrap(dict(os.environ if base is None else base))
    for name in _DISCOVERY_OVERRIDES:
        env.pop(name, None)
    log_dir = Path(run_dir) / "ros_log"
    log_dir.mkdir(parents=True, exist_ok=True)
    env.update({
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": discovery_range,
        "ROS_LOG_DIR": str(log_dir),
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(share_file(FAST_DISCOVERY_PROFILE)),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "PYTHONUNBUFFERED": "1",
    })
    return env


def _paths_in_use() -> set[str]:
    """Every /dev/shm path some process has mapped or open (from /proc/*/maps and fd)."""
    used: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            with open(proc / "maps", encoding="utf-8", errors="replace") as maps:
                used.update(line.split(None, 5)[-1].strip() for line in maps if "/dev/shm/" in line)
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(target)
        except OSError:
            continue  # the process ended, or is not ours to read
    return used


def clean_fastdds_shm(min_age_s: float = 5.0, shm: Path = Path("/dev/shm")) -> list[Path]:
    """Remove Fast DDS shared-memory segments, port files and semaphores that no process
    maps or holds open (left behind by killed participants; they slow later discovery).
    Files younger than ``min_age_s`` are kept: a starting participant may not have mapped
    its new segment yet. Returns the removed paths."""
    candidates = [p for p in shm.glob("*fastrtps_*") if p.is_file()]
    if not candidates:
        return []
    in_use = _paths_in_use()
    now = time.time()
    removed = []
    for path in candidates:
        try:
            if str(path) in in_use or now - path.stat().st_mtime < min_age_s:
                continue
            path.unlink()
            removed.append(path)
        except OSError:
            continue
    return removed
