"""Python package ``lightplace_ros``: pip-installable (editable) and colcon-buildable (ament_python)."""
from setuptools import find_packages, setup

setup(
    name="lightplace_ros",
    version="0.1.0",
    packages=find_packages(include=["lightplace_ros", "lightplace_ros.*"]),
    python_requires=">=3.10",
    entry_points={"console_scripts": ["lightplace = lightplace_ros.cli:main"]},
)
