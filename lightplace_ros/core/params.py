"""Where the default parameter files live: ``params/`` of a source checkout or editable install,
else ``<prefix>/share/lightplace_ros/params`` of a colcon or wheel install."""
from __future__ import annotations

import sys
from pathlib import Path


def params_file(name: str) -> Path:
    """Path of ``params/<name>``; FileNotFoundError naming both places looked in."""
    candidates = (Path(__file__).resolve().parents[2] / "params" / name,
                  Path(sys.prefix) / "share" / "lightplace_ros" / "params" / name)
    for path in candidates:
        if path.exists():
            return path
    raise FileNotFoundError(f"params/{name} not found in {candidates[0].parent} nor {candidates[1].parent}")
