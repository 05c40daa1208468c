"""``rosdep install --from-paths`` gets every run dependency (issue 27): each dependency of the
package manifests is a rosdep key of ROS 2 Jazzy on Ubuntu noble (the keys checked against
ros/rosdistro, committed in test/data/rosdep_keys_jazzy_noble.txt with their source) or one of
this repository's packages, and every third-party module the code imports is covered by a
declared key or by package.xml's no-key list (what docs/install-robot.md's pip step installs)."""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MANIFESTS = [ROOT / "package.xml", ROOT / "msg_defs" / "package.xml"]
KEYS_FILE = ROOT / "test" / "data" / "rosdep_keys_jazzy_noble.txt"
DEPEND_TAGS = ("depend", "build_depend", "build_export_depend", "buildtool_depend",
               "buildtool_export_depend", "exec_depend", "test_depend", "doc_depend")
#: the rosdep key of a Python module whose key is not its name (a ROS package's is its name)
PYTHON_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
               "aiohttp": "python3-aiohttp", "segno": "python3-segno"}
RUN_CODE = [*sorted((ROOT / "lightplace_ros").rglob("*.py")),
            *sorted((ROOT / "launch").glob("*.py"))]


def checked_keys() -> dict[str, set[str]]:
    """The data file's keys by section (the rosdistro file they were found in)."""
    sections: dict[str, set[str]] = {}
    for line in KEYS_FILE.read_text().splitlines():
        if line.startswith("["):
            current = sections.setdefault(line.strip("[]"), set())
        elif line.strip() and not line.startswith("#"):
            current.add(line.split()[0])
    return sections


def own_packages() -> set[str]:
    return {ET.parse(path).findtext("name") for path in MANIFESTS}


def depends(path: Path) -> list[str]:
    return [e.text.strip() for tag in DEPEND_TAGS for e in ET.parse(path).getroot().iter(tag)]


def no_key_modules() -> set[str]:
    """The modules package.xml's comment lists as having no rosdep key."""
    return set(re.findall(r"^\s*no-key: (\S+) ", (ROOT / "package.xml").read_text(), re.M))


def imported_modules() -> dict[str, str]:
    """Top-level third-party modules the run-time code imports (at import time or lazily in a
    function) -> a file importing it."""
    own = own_packages() | {"__future__"}
    found: dict[str, str] = {}
    for path in RUN_CODE:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in own:
                    found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_the_data_file_names_its_source_and_holds_both_databases():
    header = KEYS_FILE.read_text()
    assert "https://github.com/ros/rosdistro" in header
    assert re.search(r"commit +[0-9a-f]{40} \(\d{4}-\d\d-\d\d", header)
    assert set(checked_keys()) == {"rosdep/python.yaml", "jazzy/distribution.yaml"}


def test_every_manifest_dependency_is_a_checked_rosdep_key_or_our_own_package():
    allowed = set().union(*checked_keys().values()) | own_packages()
    for path in MANIFESTS:
        names = depends(path)
        assert names, path
        unknown = sorted(set(names) - allowed)
        assert not unknown, (f"{path.relative_to(ROOT)} depends on {unknown}: not a rosdep key "
                             f"of jazzy/noble in {KEYS_FILE.name} (check ros/rosdistro, add it "
                             f"there with its source) nor a package of this repository")
        assert len(names) == len(set(names)), f"{path.name} names a dependency twice"


def test_every_imported_third_party_module_is_declared_or_listed_as_having_no_key():
    declared = set(depends(ROOT / "package.xml"))
    no_key = no_key_modules()
    assert {"gtsam", "mcap", "threadpoolctl"} <= no_key
    assert not {PYTHON_KEYS.get(m, m) for m in no_key} & declared, "declared and listed no-key"
    missing = {module: path for module, path in imported_modules().items()
               if PYTHON_KEYS.get(module, module) not in declared and module not in no_key}
    assert not missing, (f"imported but neither an exec_depend of package.xml nor in its no-key "
                         f"list: {missing}")


def test_the_import_scan_sees_lazy_and_launch_file_imports():
    modules = imported_modules()
    assert {"gtsam", "threadpoolctl", "tqdm", "launch_ros", "rclpy", "numpy"} <= set(modules)
    assert not {"os", "json", "lightplace_ros", "lightplace_msgs"} & set(modules)
