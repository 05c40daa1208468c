"""Where a user's field settings live: one config folder that ``lightplace calibrate`` writes and
every field start (``field.launch.py``, ``lightplace field``, ``lightplace rehearse``) reads.

The package's own ``params/`` is no place for them: a plain colcon install launches from
``install/.../share`` copies, which a rebuild overwrites and an edit of the source tree does not
reach. The folder (default ``~/.config/lightplace``, or ``$LIGHTPLACE_CONFIG_DIR``) holds
``field.yaml`` (the ROS params file) and ``levels/field.yaml`` (the room: grid, boxes, lights,
reflectivity). :func:`ensure_config` makes it from the package's files the first time (the
params file's ``level:`` then names the folder's level file), so calibration and the measured
layout go there; a start uses it once it exists, else the package's files.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

CONFIG_ENV = "LIGHTPLACE_CONFIG_DIR"
PARAMS_NAME = "field.yaml"
LEVEL_NAME = Path("levels") / "field.yaml"
#: the paper's other field room (no unknown lights, five configured; the same boxes and
#: desired map), copied into the config folder beside ``field.yaml``
OTHER_ROOMS = (Path("levels") / "field-no-unknown.yaml",)


def default_config_dir() -> Path:
    """``$LIGHTPLACE_CONFIG_DIR``, else ``$XDG_CONFIG_HOME/lightplace``, else
    ``~/.config/lightplace``."""
    if os.environ.get(CONFIG_ENV):
        return Path(os.environ[CONFIG_ENV]).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME") or "~/.config"
    return Path(base).expanduser() / "lightplace"


class ConfigError(ValueError):
    """A named config folder that cannot be used (missing, not a folder, no field.yaml)."""


def field_params_file(config_dir: str | Path | None = None) -> Path:
    """The params file a field start reads: the config folder's, once made, else (no folder
    named by ``config_dir`` or ``$LIGHTPLACE_CONFIG_DIR``) the package's
    ``params/field.yaml``. ConfigError for a named folder that is missing, not a folder or
    without ``field.yaml``: a typo must not start an uncalibrated run."""
    folder = Path(config_dir or default_config_dir()).expanduser()
    own = folder / PARAMS_NAME
    if config_dir or os.environ.get(CONFIG_ENV):
        named = f"--config-dir {config_dir}" if config_dir else f"${CONFIG_ENV}={folder}"
        if not folder.exists():
            raise ConfigError(f"{named}: no such folder (`lightplace config init` makes it; "
                              f"name none to run on the package's settings)")
        if not folder.is_dir():
            raise ConfigError(f"{named}: not a folder")
        if not own.is_file():
            raise ConfigError(f"{named}: the folder has no {PARAMS_NAME} (`lightplace "
                              f"config init` makes it)")
    if own.is_file():
        return own
    from lightplace_ros.core.params import params_file
    return params_file(PARAMS_NAME)


def ensure_config(config_dir: str | Path | None = None) -> tuple[Path, Path, bool]:
    """The config folder's params and level files, made from the package's on first use
    (the params file's ``level:`` pointing at the folder's level file, comments kept);
    the third value says whether they were made now. OSError when the folder is unwritable."""
    from lightplace_ros.core.field.calibration import update_params_text
    from lightplace_ros.core.params import params_file
    folder = Path(config_dir or default_config_dir()).expanduser().resolve()
    params, level = folder / PARAMS_NAME, folder / LEVEL_NAME
    made = False
    if not level.is_file():
        level.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(params_file(str(LEVEL_NAME)), level)
        made = True
    for room in OTHER_ROOMS:      # --level field-no-unknown then finds the folder's copy
        if not (folder / room).is_file():
            shutil.copyfile(params_file(str(room)), folder / room)
    if not params.is_file():
        text = params_file(PARAMS_NAME).read_text(encoding="utf-8")
        params.write_text(update_params_text(text, {"level": str(level)}), encoding="utf-8")
        made = True
    return params, level, made


def field_level(name_or_file: str, config_dir: str | Path | None = None) -> str:
    """What a run's ``level`` parameter says for ``--level NAME_OR_FILE``: an existing file as
    an absolute path (the nodes may start elsewhere), a name with a file in the config
    folder's ``levels/`` that file (the room as calibrated and measured there), else the name
    (a built-in level or one of the package's ``params/levels``)."""
    path = Path(name_or_file).expanduser()
    if path.is_file():
        return str(path.resolve())
    own = Path(config_dir or default_config_dir()).expanduser() / "levels" / f"{name_or_file}.yaml"
    if "/" not in str(name_or_file) and own.is_file():
        return str(own.resolve())
    return str(name_or_file)
