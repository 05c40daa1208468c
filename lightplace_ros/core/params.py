"""Where this package's data files (``params/``, ``launch/``) are, however it was installed.

One lookup for every kind of install:
- a source checkout, an editable pip install or a ``colcon build --symlink-install``: the file
  next to the package (symlinks resolved);
- a plain ``colcon build`` or a wheel install: ``<prefix>/share/lightplace_ros/<file>`` of the
  first prefix that registers ``lightplace_ros`` in the ament index
  (``<prefix>/share/ament_index/resource_index/packages/lightplace_ros``). The prefixes are the
  one this code was installed into, then ``AMENT_PREFIX_PATH`` (what ``source
  install/setup.bash`` sets), then the interpreter's prefix.
Pure standard library: the ament index is a directory layout, no ROS import needed.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = "lightplace_ros"
_AMENT_MARKER = Path("share", "ament_index", "resource_index", "packages", PACKAGE)


def _install_prefixes() -> list[Path]:
    """Candidate install prefixes, most specific first (see module doc)."""
    here = Path(__file__).resolve()
    # <prefix>/lib/pythonX.Y/site-packages/lightplace_ros/core/params.py
    own = [here.parents[5]] if len(here.parents) > 5 else []
    ament = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return own + ament + [Path(sys.prefix)]


def share_file(relative: str) -> Path:
    """Path of the data file ``relative`` (e.g. ``params/levels``) of this package.
    Raises FileNotFoundError naming every place looked in."""
    source = Path(__file__).resolve().parents[2] / relative
    if source.exists():
        return source
    looked = [source.parent]
    for prefix in _install_prefixes():
        if (prefix / _AMENT_MARKER).is_file():
            installed = prefix / "share" / PACKAGE / relative
            if installed.exists():
                return installed
            looked.append(installed.parent)
    raise FileNotFoundError(f"{relative} not found in {', '.join(map(str, looked))} nor in the "
                            f"share/{PACKAGE} of any prefix on AMENT_PREFIX_PATH")


def params_file(name: str) -> Path:
    """Path of ``params/<name>``; FileNotFoundError naming the places looked in."""
    return share_file(f"params/{name}")


def read_yaml(path: str | Path):
    """The YAML data of a text file. ValueError with one line saying what is wrong and where
    (missing, unreadable, not text, not YAML: ``line 4, column 1: found character ...``)."""
    import yaml
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ValueError(f"{path}: not valid YAML ({where}{getattr(exc, 'problem', None) or exc})") from None
