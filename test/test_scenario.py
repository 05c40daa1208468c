"""Task levels and seeded scenarios."""
import numpy as np
import pytest

from lightplace_ros.core.scenario import LEVEL_DIR, LEVELS, ScenarioError, load_level, make_scenario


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
