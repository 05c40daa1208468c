"""The user's field settings live in one config folder (issue 27, "Where the field settings
live"): ``lightplace calibrate`` writes it, and every field start reads it."""
from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.field_config import ConfigError, ensure_config, field_params_file
from lightplace_ros.field_graph import FieldOptions, prepare_run

A = 2500.0   # the sensor of this test: 2500 units at 1 m from a light at full brightness


def _readings(path):
    """Readings exactly A / d^2 at a few distances: the fit must give back A."""
    rows = ["distance_m,reading"] + [f"{d},{A / d**2}" for d in (0.5, 1.0, 1.5, 2.0, 3.0)
                                      for _ in range(2)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_calibration_goes_to_the_config_folder_and_a_field_start_uses_it(tmp_path, monkeypatch):
    config = tmp_path / "config"
    monkeypatch.setenv("LIGHTPLACE_CONFIG_DIR", str(config))
    with pytest.raises(ConfigError, match="no such folder"):   # named but not made yet
        field_params_file()
    done = subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "calibrate",
                           str(_readings(tmp_path / "r.csv")), "--no-background"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert f"made the field config folder {config}" in done.stdout
    params = field_params_file()
    assert params == config / "field.yaml"
    data = yaml.safe_load(params.read_text())
    constant = data["light_sensor"]["ros__parameters"]["sensor_intensity_constant"]
    assert constant == pytest.approx(A, rel=1e-4)
    # the copy keeps the package file's comments and names the folder's level file
    assert "# `lightplace calibrate` writes this" in params.read_text()
    level = data["/**"]["ros__parameters"]["level"]
    assert level == str(config / "levels" / "field.yaml")
    assert make_scenario(level, 1, 0).world.nx == 13
    # a field start copies the config folder's settings and its level into its run folder
    run = prepare_run(field_params_file(), FieldOptions(), tmp_path / "runs")
    assert run.node_setting("light_sensor", "sensor_intensity_constant") == pytest.approx(A, 1e-4)
    assert run.node_setting("belief", "level") == str(run.folder / "level.yaml")
    assert (run.folder / "level.yaml").read_text() == (config / "levels" / "field.yaml").read_text()


def test_config_folder_is_made_once_and_then_left_as_the_user_edited_it(tmp_path):
    params, level, made = ensure_config(tmp_path)
    assert made and params.is_file() and level.is_file()
    params.write_text(params.read_text() + "# edited\n")
    again, _, made_again = ensure_config(tmp_path)
    assert again == params and not made_again and again.read_text().endswith("# edited\n")


def test_a_resumed_start_numbers_its_bag_and_logs_after_every_earlier_start(tmp_path, monkeypatch):
    """``bag_N.k.mcap`` (start N's recorder restarted) is still start N: the next start is the
    highest N + 1, whatever the number of files."""
    monkeypatch.delenv("LIGHTPLACE_CONFIG_DIR", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))    # none made: the package's
    run = prepare_run(field_params_file(), FieldOptions(), tmp_path / "runs")
    assert run.bag.name == "bag_1.mcap" and run.log_dir.name == "start_1"
    for name in ("bag_1.mcap", "bag_1.1.mcap", "bag_1.2.mcap"):
        (run.folder / name).write_bytes(b"")
    save_checkpoint(run.checkpoint("planner"), {"step": 0, "run_id": run.run_id})
    again = prepare_run(field_params_file(), FieldOptions(), tmp_path / "runs", resume=run.folder)
    assert again.bag.name == "bag_2.mcap" and again.log_dir.name == "start_2"


def test_calibration_writes_the_reflectivity_into_both_rooms_of_the_config_folder(tmp_path):
    """The paper's two field rooms have the same boxes: a fitted reflectivity goes into the
    config folder's levels/field.yaml and levels/field-no-unknown.yaml alike (it went into the
    first only, so a field-no-unknown run kept the package's 0.63)."""
    from lightplace_ros.cli import main
    config = tmp_path / "config"
    readings = tmp_path / "r.csv"
    # a wall 0.5 m behind the light at 1.5 m (path 2.5 m) with reflectivity 0.4, besides the
    # direct readings of _readings
    rows = ["distance_m,reading,brightness,reflected_distance_m"] + [
        f"{d},{A / d**2},1.0," for d in (0.5, 1.0, 1.5, 2.0, 3.0) for _ in range(2)] + [
        f"1.5,{A / 1.5**2 + 0.4 * A / 2.5**2},1.0,2.5" for _ in range(4)]
    readings.write_text("\n".join(rows) + "\n")
    assert main(["calibrate", str(readings), "--no-background", "--config-dir", str(config)]) == 0
    for room in ("field.yaml", "field-no-unknown.yaml"):
        level = yaml.safe_load((config / "levels" / room).read_text())
        assert level["reflectivity"] == pytest.approx(0.4, abs=0.02), room
