"""Task levels, seeded scenarios and explicit (measured) layouts."""
import dataclasses
import hashlib
import re

import numpy as np
import pytest
import yaml

from lightplace_ros.core.light.scenario import (CLIP_DISTANCE, INTENSITY_CONSTANT, LEVEL_DIR, LEVELS,
                                          ScenarioError, load_level, make_scenario)
from lightplace_ros.core.light.world import Box, Circle


def test_same_seeds_same_scenario_bit_for_bit():
    a, b = make_scenario("A", 3, 1), make_scenario("A", 3, 1)
    assert a.world == b.world and a.start_cell == b.start_cell
    for field in ("desired", "unknown"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes()
    assert a.unknown_lights.positions.tobytes() == b.unknown_lights.positions.tobytes()
    other_run = make_scenario("A", 3, 2)
    assert other_run.world == a.world and other_run.desired.tobytes() == a.desired.tobytes()
    assert make_scenario("A", 4, 1).world != a.world


def test_scenario_contents_follow_the_level():
    level = LEVELS["B"]
    s = make_scenario(level, 0, 0)
    assert len(s.world.obstacles) == level.n_obstacles
    assert s.unknown_lights.n_lights == level.n_unknown_lights
    assert s.target_lights.n_lights == level.n_target_lights
    s.unknown_lights.validate(s.world)
    s.target_lights.validate(s.world)
    assert np.all(s.unknown_lights.brightness == level.unknown_brightness)
    assert s.desired.shape == s.unknown.shape == (s.world.free_cells.size,)
    assert s.world.free_mask[s.start_cell]
    assert s.unknown.mean() < s.desired.mean()


def test_yaml_levels_match_builtins():
    for name, level in LEVELS.items():
        assert load_level(LEVEL_DIR / f"{name}.yaml") == level


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("- 1\n- 2\n", "mapping"),
    ("n_obstacles: 3\n", "missing"),
    ("n_obstacles: 3\nn_unknown_lights: 4\nn_target_lights: 2\nn_configured_lights: 2\ncolour: red\n", "unknown"),
    ("n_obstacles: -1\nn_unknown_lights: 4\nn_target_lights: 2\nn_configured_lights: 2\n", "non-negative"),
    ("n_obstacles: 1\nn_unknown_lights: 4\nn_target_lights: 2\nn_configured_lights: 2\n"
     "obstacle_side_range: [0.7, 0.3]\n", "obstacle_side_range"),
    ("n_obstacles: 1\nn_unknown_lights: 4\nn_target_lights: 0\nn_configured_lights: 2\n", "at least one"),
    ("n_obstacles: [1\n", "YAML"),
])
def test_bad_level_files(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        load_level(path)


def test_unknown_level_name():
    with pytest.raises(ScenarioError, match="no level named"):
        load_level("Z")


# --- explicit layouts (measured obstacles and lights in the level file) ---------------------

#: sha256 prefixes of the seeded draws (obstacles, unknown lights, target lights, start cell)
#: at env 2, run 1, recorded before level files could list them: these must never change.
#: digests of the seeded draws (target lights from their own stream since the regime sweep)
PINNED_DRAWS = {"A": "128af7884eb59406", "B": "b81e7268be91dd00", "C": "3214cacfa3ed7da3",
                "field": "30cab1c29251c2ab"}
BASE = {"n_configured_lights": 2, "n_unknown_lights": 3, "n_target_lights": 2, "n_obstacles": 2}


def _draws_digest(s) -> str:
    obstacles = np.array([(o.cx, o.cy, o.half_w, o.half_h) for o in s.world.obstacles])
    parts = (obstacles, s.unknown_lights.positions, s.unknown_lights.brightness,
             s.target_lights.positions, np.array([s.start_cell], float))
    return hashlib.sha256(b"".join(np.ascontiguousarray(p, "<f8").tobytes() for p in parts)).hexdigest()[:16]


def _write(tmp_path, fields, name="measured.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(fields))
    return path


@pytest.mark.parametrize("name", sorted(PINNED_DRAWS))
def test_builtin_levels_draw_as_before(name):
    assert _draws_digest(make_scenario(name, 2, 1)) == PINNED_DRAWS[name]


def test_explicit_obstacles_appear_exactly_as_given(tmp_path):
    fields = {**BASE, "reflectivity": 0.6, "obstacles": [
        {"box": [1.0, 1.5, 0.5, 0.3]}, {"box": [3.0, 3.2, 0.4, 0.6], "reflectivity": 0.2},
        {"circle": [2.5, 1.0, 0.25]}]}
    del fields["n_obstacles"]                      # the count follows from the list
    level = load_level(_write(tmp_path, fields))
    assert level.n_obstacles == 3 and dataclasses.replace(level) == level
    s = make_scenario(level, 4, 0)
    assert s.world.obstacles == (Box(1.0, 1.5, 0.25, 0.15, 0.6), Box(3.0, 3.2, 0.2, 0.3, 0.2),
                                 Circle(2.5, 1.0, 0.25, 0.6))
    for lights in (s.unknown_lights, s.target_lights):   # seeded, outside the listed obstacles
        lights.validate(s.world)
    assert make_scenario(level, 5, 0).world == s.world


def test_explicit_target_lights_give_the_free_space_inverse_square_map(tmp_path):
    targets = [[0.5, 0.5], [2.2, 3.9], [4.0, 1.0]]
    level = load_level(_write(tmp_path, {**BASE, "n_target_lights": 3, "target_lights": targets}))
    s = make_scenario(level, 0, 0)
    assert s.target_lights.positions.tolist() == targets and np.all(s.target_lights.brightness == 1.0)
    points = s.world.cell_centres[s.world.free_cells]
    d = np.linalg.norm(points[:, None, :] - np.array(targets)[None], axis=-1)
    expected = (INTENSITY_CONSTANT / np.maximum(d, CLIP_DISTANCE) ** 2).sum(axis=1)
    np.testing.assert_allclose(s.desired, expected, rtol=1e-12)


def test_explicit_unknown_lights_keep_the_other_seeded_parts(tmp_path):
    plain = load_level(_write(tmp_path, {**BASE, "unknown_brightness": 0.3}, "plain.yaml"))
    seeded = make_scenario(plain, 3, 0)
    listed = [[0.2, 0.2], [4.3, 4.3, 0.8], [2.0, 4.4]]
    s = make_scenario(load_level(_write(tmp_path, {**BASE, "unknown_brightness": 0.3,
                                                   "unknown_lights": listed})), 3, 0)
    assert s.unknown_lights.positions.tolist() == [p[:2] for p in listed]
    assert s.unknown_lights.brightness.tolist() == [0.3, 0.8, 0.3]
    assert s.world == seeded.world and s.start_cell == seeded.start_cell
    assert np.array_equal(s.target_lights.positions, seeded.target_lights.positions)
    assert np.array_equal(s.desired, seeded.desired)


def test_listing_the_seeded_layout_reproduces_the_scenario_bit_for_bit(tmp_path):
    seeded = make_scenario("field", 1, 0)
    fields = yaml.safe_load((LEVEL_DIR / "field.yaml").read_text())
    fields.update(
        obstacles=[{"box": [o.cx, o.cy, 2 * o.half_w, 2 * o.half_h]} for o in seeded.world.obstacles],
        target_lights=seeded.target_lights.positions.tolist(),
        unknown_lights=seeded.unknown_lights.positions.tolist())
    s = make_scenario(load_level(_write(tmp_path, fields)), 1, 0)
    assert s.world == seeded.world and s.start_cell == seeded.start_cell
    for part in ("desired", "unknown"):
        assert np.array_equal(getattr(s, part), getattr(seeded, part))
    assert np.array_equal(s.unknown_lights.brightness, seeded.unknown_lights.brightness)


BOX = {"box": [3, 3, 0.5, 0.5]}


@pytest.mark.parametrize("fields, message", [
    ({"obstacles": [{"box": [1, 1, 0.5, 0.0]}, BOX]},
     r"obstacles entry 1 .*width and height must be positive"),
    ({"obstacles": [BOX, {"circle": [3, 3, -0.1]}]}, r"obstacles entry 2 .*radius must be positive"),
    ({"obstacles": [{"box": [4.4, 1, 0.5, 0.5]}, BOX]},
     r"obstacles entry 1 .*not inside the workspace \[0, 4.55\] x \[0, 4.55\]"),
    ({"obstacles": [[1, 1, 0.5, 0.5], BOX]}, r"obstacles entry 1 .*expected \{box:"),
    ({"obstacles": [{"box": [1, 1, 0.5, 0.5], "circle": [3, 3, 1]}, BOX]},
     r"obstacles entry 1 .*expected \{box:"),
    ({"obstacles": [{"box": [1, 1, 0.5, 0.5], "colour": "red"}, BOX]},
     r"obstacles entry 1 .*optionally with reflectivity"),
    ({"obstacles": [{"box": [1, 1, "wide", 0.5]}, BOX]}, r"obstacles entry 1 .*numbers"),
    ({"obstacles": [{"box": [1, 1, 0.5]}, BOX]}, r"obstacles entry 1 .*cx, cy, width, height"),
    ({"obstacles": [{"box": [1, 1, 0.5, 0.5], "reflectivity": "shiny"}, BOX]},
     r"obstacles entry 1 .*reflectivity must be a number"),
    ({"obstacles": [{"box": [1, 1, 0.5, 0.5], "reflectivity": 1.5}, BOX]},
     r"obstacles entry 1 .*reflectivity must be a number in \[0, 1\], got 1.5"),
    ({"obstacles": [{"box": [1, 1, 0.5, 0.5]}]}, r"n_obstacles is 2 but obstacles has 1"),
    ({"obstacles": {"box": [1, 1, 0.5, 0.5]}}, r"obstacles must be a list of"),
    ({"obstacles": None}, r"obstacles must be a list of"),
    ({"target_lights": [[1, 1], [5, 1]]}, r"target_lights entry 2 \[5, 1\]: outside the workspace"),
    ({"target_lights": [[1, 1], [1, True]]}, r"target_lights entry 2 .*expected \[x, y\]"),
    ({"target_lights": [[1, 1], [1, 1, 1]]}, r"target_lights entry 2 .*expected \[x, y\]"),
    ({"target_lights": [[1, 1]], "obstacles": [{"box": [1, 1, 0.5, 0.5]}, BOX],
      "n_target_lights": 1}, r"target_lights entry 1 \[1.0, 1.0\]: inside obstacles entry 1"),
    ({"target_lights": [], "n_target_lights": 0}, r"at least one target"),
    ({"unknown_lights": [[1, 1], [2, 2, 1.5], [3, 3]]},
     r"unknown_lights entry 2 .*brightness must be in \[0, 1\]"),
    ({"unknown_lights": [[1, 1], [2, 2], [3, 3]],
      "obstacles": [{"circle": [2, 2, 0.3]}, BOX]},
     r"unknown_lights entry 2 \[2.0, 2.0\]: inside obstacles entry 1"),
    ({"unknown_lights": "none"}, r"unknown_lights must be a list of \[x, y\] or \[x, y, brightness\]"),
])
def test_bad_explicit_layouts_name_the_file_and_entry(tmp_path, fields, message):
    path = _write(tmp_path, {**BASE, **fields}, "bad.yaml")
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: .*{message}"):
        load_level(path)


def test_listed_light_inside_a_seeded_obstacle_names_the_seed(tmp_path):
    path = _write(tmp_path, {**BASE, "n_obstacles": 16, "obstacle_side_range": [0.7, 0.7],
                             "target_lights": [[1.0, 1.0], [2.0, 2.0]]})
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: level 'measured', env 0: "
                                            r"target_lights entry 2 \[2.0, 2.0\]: inside seeded obstacle"):
        make_scenario(str(path), 0, 0)


# --- study regimes (params/regimes.yaml) ----------------------------------------------------------

@pytest.mark.parametrize("level", ["A", "B", "C"])
def test_dim_unknown_regime_changes_only_the_unknown_light(level):
    """The regime scales the unknown brightness 0.1 -> 0.02: light is linear in brightness, so
    L^u is exactly 0.2 times the default's, while world, desired map and start stay the same;
    and L^u < L^d holds in >= 95 % of free cells of every study environment."""
    for env in range(1, 6):
        base, dim = (make_scenario(level, env, 3, regime) for regime in ("default", "dim-unknown"))
        assert dim.world == base.world and dim.start_cell == base.start_cell
        np.testing.assert_array_equal(dim.desired, base.desired)
        np.testing.assert_allclose(dim.unknown, 0.2 * base.unknown, rtol=1e-12)
        assert np.mean(dim.unknown < dim.desired) >= 0.95


def test_regime_errors_name_the_problem(tmp_path):
    from lightplace_ros.core.light.scenario import apply_regime
    with pytest.raises(ScenarioError, match="unknown regime 'bright'.*default, dim-unknown"):
        make_scenario("A", 1, 0, "bright")
    listed = load_level(_write(tmp_path, {**BASE, "unknown_lights": [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]}))
    assert apply_regime(listed, "default") is listed
    with pytest.raises(ScenarioError, match="clip_distance must be in"):
        load_level(_write(tmp_path, {**BASE, "clip_distance": 0.5}))
    with pytest.raises(ScenarioError, match="placement_objective must be one of l1, l2"):
        load_level(_write(tmp_path, {**BASE, "placement_objective": "rmse"}))


def test_clip_distance_reaches_both_models():
    """A level's clip distance is the one its scenario's truth and prediction models use."""
    import dataclasses
    level = dataclasses.replace(LEVELS["A"], clip_distance=0.05)
    s = make_scenario(level, 1, 0)
    assert s.truth_model().clip_distance == s.prediction_model().clip_distance == 0.05
    assert make_scenario("A", 1, 0).truth_model().clip_distance == CLIP_DISTANCE


def test_warehouse40_is_level_a_scaled_by_area():
    """The 40x40 level file is level A at 40x40 by the rule in its comment: each count times
    1600 / 169, rounded (8 -> 75.7 -> 76, 40 -> 378.7 -> 379, 7 -> 66.3 -> 66, 10 -> 94.7 -> 95)."""
    from lightplace_ros.core.light.scenario import scaled_level
    scaled = scaled_level("A", (40, 40), name="warehouse40")
    assert scaled == load_level("warehouse40")
    counts = [round(c * 1600 / 169) for c in (8, 40, 7, 10)]
    assert [scaled.n_obstacles, scaled.n_unknown_lights, scaled.n_target_lights,
            scaled.n_configured_lights] == counts == [76, 379, 66, 95]
    same = scaled_level("C", (13, 13))
    assert same.name == "C-13x13" and dataclasses.replace(same, name="C") == LEVELS["C"]
    assert scaled_level("A", (25, 25)).n_obstacles == 30          # 8 * 625 / 169 = 29.6
    assert scaled_level("A", (26, 13)).n_target_lights == 14      # exactly twice


def test_a_listed_layout_cannot_be_scaled(tmp_path):
    from lightplace_ros.core.light.scenario import scaled_level
    path = tmp_path / "listed.yaml"
    path.write_text("n_unknown_lights: 1\nn_target_lights: 1\nn_configured_lights: 1\n"
                    "obstacles:\n  - {box: [1.0, 1.0, 0.4, 0.4]}\n")
    with pytest.raises(ScenarioError, match="lists obstacles"):
        scaled_level(path, (20, 20))
