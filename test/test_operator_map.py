"""The operator prompt's map on a warehouse hall (issue 34): a grid wider than the terminal is
drawn in blocks of cells, still marking every light, the robot and the obstacles; a 13x13 map
is drawn cell by cell as before. Pure functions, no ROS."""
from __future__ import annotations

import numpy as np

from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.operator_prompt import map_block, render_map


def _rows(text: str) -> list[str]:
    """The header and the map rows (without the legend lines)."""
    return [line for line in text.splitlines() if not line.startswith("      R robot")
            and not line.startswith("      each mark")]


def test_a_hall_is_drawn_in_blocks_that_fit_the_terminal_and_keep_every_mark():
    hall = make_scenario("warehouse57", 1, 0)
    world = hall.world
    lights = np.asarray(hall.level.target_lights, dtype=float)
    box = world.obstacles[0]
    lights[1] = (box.cx, box.cy)                  # a light inside a rack
    text = render_map(world, lights, hall.start_cell, width=80)
    k = map_block(world.nx, 80)
    assert k == 3 and f"each mark is a block of {k}x{k} cells" in text
    assert max(len(line) for line in _rows(text)) <= 80
    rows = {int(line[:3]): line for line in _rows(text)[1:]}
    for number, p in enumerate(lights, 1):
        c, r = world.col_row(world.nearest_cell(p))
        mark = rows[r // k * k][6 + 3 * (c // k):9 + 3 * (c // k)].rstrip()
        assert mark[1:] == str(number) and mark[0] == ("#" if number == 2 else mark[0]), mark
    c, r = world.col_row(hall.start_cell)
    assert rows[r // k * k][6 + 3 * (c // k)] == "R"
    marks = "".join(line[6::3] for line in rows.values())
    assert {".", ":", "#"} <= set(marks)          # free, partly rack, all rack


def test_a_small_map_is_drawn_cell_by_cell_as_before():
    field = make_scenario("field", 1, 0)
    world = field.world
    lights = world.cell_centres[world.free_cells[[0, 40]]]
    assert map_block(world.nx, 80) == 1
    assert render_map(world, lights, field.start_cell, width=80) == \
        render_map(world, lights, field.start_cell)
    assert "each mark" not in render_map(world, lights, field.start_cell, width=80)
