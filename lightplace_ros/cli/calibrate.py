"""``lightplace calibrate READINGS.csv``: fit the light intensity constant (and reflectivity).

Take readings with the robot's sensor at measured distances from one configured light at full
brightness (and, for the reflectivity, with a measured mirror path off a box or wall; see
lightplace_ros/core/field/calibration.py for the CSV columns), then

    lightplace calibrate readings.csv

prints the fit and writes ``sensor_intensity_constant`` into the field params file and
``reflectivity`` into the field level files of both rooms (comments and layout kept) of the
config folder (``lightplace_ros.field_config``: ``--config-dir``, default
``~/.config/lightplace``, made from the package's files on first use), which every field start
reads, on a colcon install too.
``--params``/``--level-file`` write other files instead. Exit 1 on unusable readings.
"""
from __future__ import annotations

import argparse

from lightplace_ros.cli import checks


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("readings", help="CSV: distance_m, reading[, brightness, reflected_distance_m]")
    parser.add_argument("--config-dir", default=None,
                        help="the field config folder to write into (default: "
                             "$LIGHTPLACE_CONFIG_DIR, else ~/.config/lightplace)")
    parser.add_argument("--params", help="write sensor_intensity_constant into this ROS params "
                                         "file instead of the config folder's")
    parser.add_argument("--level-file", help="write the fitted reflectivity into this level "
                                             "YAML instead of the config folder's")
    parser.add_argument("--no-background", action="store_true",
                        help="fit no ambient-light offset (dark room)")


def run(args) -> int:
    from lightplace_ros.core.field.calibration import CalibrationError, fit, load_readings
    import numpy as np
    if args.config_dir is not None:       # made when missing; a file there cannot be
        checks.folder_to_make("--config-dir", args.config_dir)
    targets = {flag: checks.input_file(flag, path, writable=True)
               for flag, path in (("--params", args.params), ("--level-file", args.level_file)) if path}
    readings = load_readings(checks.input_file("readings", args.readings))
    if "--level-file" in targets and not np.isfinite(readings.reflected_distance).any():
        from lightplace_ros.cli.boundary import UsageError
        raise UsageError(f"--level-file {args.level_file}: the readings have no "
                         f"reflected_distance_m, so no reflectivity is fitted to write there; "
                         f"leave it out, or add readings off a box or wall")
    if (readings.reflected_distance < 0).any():
        raise CalibrationError(f"{args.readings}: a reflected_distance_m is negative; a path "
                               "length is >= 0 (leave it empty for a direct reading)")
    result = fit(readings, fit_background=not args.no_background)
    if not targets:   # made only for a fit that worked
        targets = _config_files(args.config_dir)
    print(result.summary())
    writes = [(targets.get("--params"), {"sensor_intensity_constant": result.intensity_constant})]
    if result.reflectivity is not None:
        if not 0.0 <= result.reflectivity <= 1.0:
            raise CalibrationError(f"fitted reflectivity {result.reflectivity:.3f} is outside "
                                   "[0, 1]: check the reflected path lengths")
        writes.append((targets.get("--level-file"), {"reflectivity": result.reflectivity}))
        # the config folder's other room has the same boxes: the same reflectivity
        writes += [(room, {"reflectivity": result.reflectivity})
                   for room in targets.get("rooms", ())]
    # all or nothing: every new text is made before the first file is written
    texts = [(path, values, _updated(path, values)) for path, values in writes if path is not None]
    for path, values, text in texts:
        path.write_text(text, encoding="utf-8")
        print(f"wrote {', '.join(values)} to {path}")
    return 0


def _updated(path, values: dict) -> str:
    """The text of ``path`` with ``values`` written in (CalibrationError naming the file)."""
    from lightplace_ros.core.field.calibration import CalibrationError, update_params_text
    try:
        return update_params_text(path.read_text(encoding="utf-8"), values)
    except UnicodeDecodeError:
        raise CalibrationError(f"{path}: not a text file") from None
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def _config_files(config_dir: str | None) -> dict:
    """The config folder's params and level files (made on first use), by flag, and its other
    rooms' level files (``rooms``)."""
    from lightplace_ros.cli.boundary import CommandFailed
    from lightplace_ros.field_config import OTHER_ROOMS, ensure_config
    try:
        params, level, made = ensure_config(config_dir)
    except OSError as exc:
        raise CommandFailed(f"cannot make the field config folder: {exc.strerror or exc} "
                            f"({exc.filename or config_dir})") from None
    if made:
        print(f"made the field config folder {params.parent} from the package's files")
    rooms = [params.parent / room for room in OTHER_ROOMS if (params.parent / room).is_file()]
    return {"--params": params, "--level-file": level, "rooms": rooms}
