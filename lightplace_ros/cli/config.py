"""``lightplace config init``: make the field config folder before anything else needs it.

The folder (``--config-dir``, else ``$LIGHTPLACE_CONFIG_DIR``, else
``$XDG_CONFIG_HOME/lightplace``, else ``~/.config/lightplace``) holds ``field.yaml`` (the field
mission's ROS params file), ``levels/field.yaml`` (the room: grid, boxes, lights) and
``levels/field-no-unknown.yaml`` (the paper's other room, ``--level field-no-unknown``: enter
the same measured boxes and target lights in both), copied from the package's ``params/`` (the
params file's ``level:`` then names the folder's level file). Every field start (``lightplace
field``, ``rehearse``, ``field.launch.py``) reads them once they exist, and ``lightplace
calibrate`` writes its fit into them (making them too if this was not run). A file already
there is kept as it is.

Prints one line per file: ``wrote <path>`` or ``kept <path> (already there)``. Exits 0, 1 when
the folder cannot be written, 2 for a bad flag.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from lightplace_ros.cli.boundary import CommandFailed, UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("init",),
                        help="init: copy the package's field params and level files into the "
                             "config folder (existing files are kept)")
    parser.add_argument("--config-dir", default=None,
                        help="the field config folder (default: $LIGHTPLACE_CONFIG_DIR, else "
                             "~/.config/lightplace)")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.field_config import (LEVEL_NAME, OTHER_ROOMS, PARAMS_NAME,
                                             default_config_dir, ensure_config)
    folder = Path(args.config_dir or default_config_dir()).expanduser()
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--config-dir {str(folder)!r} is a file, not a folder")
    folder = folder.resolve()
    before = {path: path.is_file()
              for path in (folder / PARAMS_NAME, folder / LEVEL_NAME,
                           *(folder / room for room in OTHER_ROOMS))}
    try:
        ensure_config(folder)
    except OSError as exc:
        raise CommandFailed(f"cannot write the config folder {folder}: "
                            f"{exc.strerror or exc}") from None
    for path, existed in before.items():
        print(f"kept {path} (already there)" if existed else f"wrote {path}", flush=True)
    return 0
