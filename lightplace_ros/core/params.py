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


#: what path_kind_problem wants -> (its noun, the stat test, why another kind will not do,
#: what a missing one is called)
_PATH_KINDS = {
    "file": ("file", "S_ISREG", "is not a regular file (a FIFO, socket or device)",
             "no such file"),
    "device": ("device", "S_ISCHR", "is not a character device (a serial sensor is one, e.g. "
               "/dev/ttyACM0)", "no such device (is the sensor plugged in? `ls /dev/ttyACM* "
               "/dev/ttyUSB*` lists the serial devices)"),
    "folder": ("folder", "S_ISDIR", "is a file, not a folder", "no such folder"),
}


def path_kind_problem(path: str | Path, want: str) -> str | None:
    """Why ``path`` is not what is wanted (``want``: "file", a regular file to read;
    "device", a character device such as a serial sensor; "folder"), or None: missing, a
    folder where a file or device is wanted, another kind, or the reason stat gives.
    Checked before opening: opening a FIFO waits for a writer, reading a device never ends."""
    import stat
    noun, test, wrong_kind, missing = _PATH_KINDS[want]
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return missing
    except (OSError, ValueError) as exc:     # ValueError: a NUL byte in the path
        return getattr(exc, "strerror", None) or str(exc)
    if want != "folder" and stat.S_ISDIR(mode):
        return f"is a folder, not a {noun}"
    if not getattr(stat, test)(mode):
        return wrong_kind
    return None


def not_a_regular_file(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as an input file, or None (``path_kind_problem(path,
    "file")``)."""
    return path_kind_problem(path, "file")


def read_yaml(path: str | Path):
    """The YAML data of a regular text file. ValueError with one line saying what is wrong
    and where (missing, a folder or FIFO, unreadable, not text, not YAML: ``line 4, column 1:
    found character ...``, a key given twice, an alias)."""
    import yaml
    path = Path(path)
    problem = not_a_regular_file(path)
    if problem:
        raise ValueError(f"{path}: {problem}")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=_strict_loader())
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ValueError(f"{path}: not valid YAML ({where}{getattr(exc, 'problem', None) or exc})") from None


def _strict_loader():
    """PyYAML's safe loader, refusing what a params, level or graph file never needs and
    what would silently change it: a key given twice (the last one would win) and aliases
    (``*name``: a few lines of them expand to gigabytes)."""
    import yaml

    class StrictLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                raise yaml.composer.ComposerError(
                    None, None, "aliases (*name) are not allowed; write the value out",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} is given twice", key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep)

    return StrictLoader
