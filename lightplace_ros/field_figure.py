"""The field result's figure (``field_result.png``), in the style of the paper's field figure:
the measured light of the final configuration as the background, the signed error (measured -
desired) at every surveyed cell, the obstacles, the placed lights and the cells the survey
could not reach."""
from __future__ import annotations

import numpy as np

from lightplace_ros.core.light.world import World
from lightplace_ros.plots import _draw_obstacles, _grid_image, plt


def field_result_figure(result: dict, world: World, path) -> None:
    """Write the figure of ``result`` (``core.field.field_result.field_result``) to ``path``."""
    x0, y0, x1, y1 = world.bounds
    fig, ax = plt.subplots(figsize=(9, 7.5), constrained_layout=True)
    cells = result["cells"]
    if cells:
        measured = np.full(world.free_cells.size, np.nan)
        surveyed = world.free_index[[c["cell"] for c in cells]]
        measured[surveyed] = [c["measured"] for c in cells]
        image = ax.imshow(_grid_image(world, measured), origin="lower", cmap="inferno",
                          extent=(x0, x1, y0, y1), vmin=0, vmax=np.nanmax(measured))
        fig.colorbar(image, ax=ax, shrink=0.8, label="measured light (model units)")
        error = np.array([c["error"] for c in cells])
        limit = max(float(np.abs(error).max()), 1e-9)
        dots = ax.scatter([c["x"] for c in cells], [c["y"] for c in cells], c=error, s=120,
                          cmap="coolwarm", vmin=-limit, vmax=limit, edgecolors="k",
                          linewidths=0.4, zorder=3)
        fig.colorbar(dots, ax=ax, shrink=0.8, label="error: measured - desired")
        for c in cells:   # white on the dark ends of the error colours
            ax.text(c["x"], c["y"], f"{c['error']:+.0f}", ha="center", va="center", fontsize=5,
                    color="w" if abs(c["error"]) > 0.6 * limit else "k", zorder=4)
    _draw_obstacles(ax, world)
    unreached = [u["cell"] for u in result["unreached"]]
    if unreached:
        ax.scatter(*world.cell_centres[unreached].T, marker="x", s=80, c="tab:cyan", zorder=4,
                   label="not reached")
    lights = np.asarray(result["configuration"].get("positions", []), float).reshape(-1, 2)
    ax.scatter(*lights.T, marker="*", s=420, c="yellow", edgecolors="k", zorder=5,
               label="placed lights")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=9)
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)",
           title=_title(result))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _title(result: dict) -> str:
    if not result["survey"]:
        return f"configuration {result['config_id']}: no survey"
    s, route = result["summary"], result["route"]
    title = (f"configuration {result['config_id']}: {s['n_cells']} cells surveyed, "
             f"route {route['length_m']:.1f} m")
    if s["n_cells"]:
        title += (f"\nRMSE {s['rmse']:.2f} (belief predicted {s['predicted_rmse']:.2f}), "
                  f"median |error| {s['median_abs_error']:.2f}, max {s['max_abs_error']:.2f}")
    return title
