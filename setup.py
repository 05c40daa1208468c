"""Python package ``lightplace_ros``: pip-installable (editable) and colcon-buildable (ament_python)."""
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "lightplace_ros"
HERE = Path(__file__).resolve().parent


def requirements(name: str) -> list[str]:
    """The pinned requirements of requirements/NAME.txt (comments and blank lines dropped)."""
    lines = (HERE / "requirements" / f"{name}.txt").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]


#: console script -> entry point. One per node (``ros2 run lightplace_ros <name>`` on a
#: colcon install); add graph nodes here as they land.
NODES = {
    "smoke_talker": "lightplace_ros.nodes.smoke_talker:main",
    "smoke_listener": "lightplace_ros.nodes.smoke_listener:main",
    "lightplace_sim": "lightplace_ros.nodes.sim_node:main",
    "lightplace_light_sensor": "lightplace_ros.nodes.light_sensor_node:main",
    "lightplace_belief": "lightplace_ros.nodes.belief_node:main",
    "lightplace_planner": "lightplace_ros.nodes.planner_node:main",
    "lightplace_placer": "lightplace_ros.nodes.placer_node:main",
    "lightplace_mission_monitor": "lightplace_ros.nodes.mission_monitor_node:main",
    "lightplace_recorder": "lightplace_ros.nodes.recorder_node:main",
    "lightplace_turtlebot_bridge": "lightplace_ros.nodes.turtlebot_bridge_node:main",
    "lightplace_kobuki_standin": "lightplace_ros.nodes.kobuki_standin_node:main",
    "lightplace_serial_lux": "lightplace_ros.nodes.serial_lux_node:main",
    "lightplace_field_survey": "lightplace_ros.nodes.field_survey_node:main",
    "lightplace_simulated_lux": "lightplace_ros.nodes.simulated_lux_node:main",
    "lightplace_scripted_operator": "lightplace_ros.nodes.scripted_operator_node:main",
    "lightplace_foxglove_bridge": "lightplace_ros.nodes.foxglove_bridge_node:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    python_requires=">=3.11,<3.14",
    # The base install (requirements/all.txt via scripts/bootstrap.sh) stays without Ray.
    extras_require={"ray": requirements("ray")},
    # Where colcon/ament expect the package marker, manifest, launch and parameter files.
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py") + glob("launch/*.yaml")),
        (f"share/{PACKAGE}/params", glob("params/*.xml") + glob("params/*.yaml")),
        (f"share/{PACKAGE}/params/levels", glob("params/levels/*.yaml")),
        (f"share/{PACKAGE}/rviz", glob("rviz/*.rviz")),
        (f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")),
        (f"share/{PACKAGE}/operator_web/static", glob(f"{PACKAGE}/operator_web/static/*")),
    ],
    entry_points={"console_scripts": ["lightplace = lightplace_ros.cli:main"]
                  + [f"{name} = {target}" for name, target in NODES.items()]},
)
