"""Matplotlib figures (Agg backend, files only)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle, Circle as CirclePatch  # noqa: E402

from lightplace_ros.core.light.world import Box, World  # noqa: E402


def _grid_image(world: World, values: np.ndarray) -> np.ndarray:
    """Free-cell values as a (ny, nx) image, blocked cells NaN."""
    image = np.full(world.n_cells, np.nan)
    image[world.free_cells] = values
    return image.reshape(world.ny, world.nx)


def _draw_obstacles(ax, world: World) -> None:
    for o in world.obstacles:
        if isinstance(o, Box):
            ax.add_patch(Rectangle((o.cx - o.half_w, o.cy - o.half_h), 2 * o.half_w, 2 * o.half_h,
                                   color="0.35", zorder=2))
        else:
            ax.add_patch(CirclePatch((o.cx, o.cy), o.radius, color="0.35", zorder=2))


def scenario_figure(scenario, path) -> None:
    """Like the paper's Fig. 1: the world with its lights, the desired map, the unknown map."""
    world = scenario.world
    x0, y0, x1, y1 = world.bounds
    fig, axes = plt.subplots(1, 3, figsize=(15, 5), constrained_layout=True)
    vmax = max(np.quantile(scenario.desired, 0.98), np.quantile(scenario.unknown, 0.98))
    panels = (("world", None), ("desired light $L^d$", scenario.desired), ("unknown light $L^u$", scenario.unknown))
    for ax, (title, values) in zip(axes, panels):
        if values is not None:
            im = ax.imshow(_grid_image(world, values), origin="lower", extent=(x0, x1, y0, y1),
                           cmap="inferno", vmin=0, vmax=vmax)
        _draw_obstacles(ax, world)
        ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", title=title, xlabel="x (m)", ylabel="y (m)")
    ax = axes[0]
    centres = world.cell_centres[world.free_cells]
    ax.scatter(*centres.T, s=4, c="0.75", zorder=1)
    ax.scatter(*scenario.unknown_lights.positions.T, marker="*", s=60, c="tab:blue", label="unknown lights",
               zorder=3)
    ax.scatter(*scenario.target_lights.positions.T, marker="o", s=50, facecolors="none", edgecolors="tab:red",
               label="target lights (desired map, no obstacles)", zorder=3)
    ax.scatter(*world.cell_centres[scenario.start_cell], marker="s", s=60, c="tab:green", label="robot start",
               zorder=3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=2)
    axes[1].scatter(*scenario.target_lights.positions.T, marker="o", s=50, facecolors="none", edgecolors="cyan")
    axes[2].scatter(*scenario.unknown_lights.positions.T, marker="*", s=40, c="cyan")
    fig.colorbar(im, ax=axes[1:], shrink=0.8, label="intensity (sensor units)")
    ratio = scenario.unknown.mean() / scenario.desired.mean()
    fig.suptitle(f"level {scenario.level.name}, env {scenario.env_seed}, run {scenario.run_seed}: "
                 f"mean L^u / mean L^d = {ratio:.2f}")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mission_figure(result: dict, path) -> None:
    """Like the paper's Fig. 1c: the final light with the placed lights and the robot's route,
    beside the desired map and the per-cell error, plus RMSE over the steps.

    ``result`` is the JSON object of ``lightplace mission`` / ``lightplace graph``; the final
    light is recomputed with the simulated truth from the scenario and the final configuration.
    """
    from lightplace_ros.core.light.lighting import LightConfiguration
    from lightplace_ros.core.mission import SimulatedEnvironment
    from lightplace_ros.core.light.scenario import make_scenario

    settings = result["settings"]
    scenario = make_scenario(settings["level"], settings["env_seed"], settings["seed"],
                             settings.get("regime", "default"))
    world = scenario.world
    final = LightConfiguration(np.asarray(result["final_configuration"]["positions"], float),
                               np.asarray(result["final_configuration"]["brightness"], float))
    env = SimulatedEnvironment(scenario, 0.0, np.random.default_rng(0))
    env.apply_configuration(final)
    x0, y0, x1, y1 = world.bounds
    fig, axes = plt.subplots(1, 4, figsize=(20, 5), constrained_layout=True)
    vmax = np.quantile(np.concatenate([scenario.desired, env.true_total]), 0.98)
    error = env.true_total - scenario.desired
    panels = ((f"final light (RMSE {result['final_rmse']:.1f})", env.true_total, "inferno", 0, vmax),
              ("desired light $L^d$", scenario.desired, "inferno", 0, vmax),
              ("final - desired", error, "coolwarm", -np.abs(error).max(), np.abs(error).max()))
    for ax, (title, values, cmap, lo, hi) in zip(axes, panels):
        im = ax.imshow(_grid_image(world, values), origin="lower", extent=(x0, x1, y0, y1),
                       cmap=cmap, vmin=lo, vmax=hi)
        _draw_obstacles(ax, world)
        ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", title=title, xlabel="x (m)", ylabel="y (m)")
        fig.colorbar(im, ax=ax, shrink=0.8)
    route = world.cell_centres[np.asarray(result["path"])]
    axes[0].plot(*route.T, "-", c="tab:cyan", lw=1.5, label="robot route")
    axes[0].scatter(*route[0], marker="s", s=50, c="tab:green", label="start", zorder=4)
    axes[0].scatter(*final.positions.T, s=30 + 120 * final.brightness, c="yellow", edgecolors="k",
                    label="placed lights (size = brightness)", zorder=4)
    axes[0].legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=2)
    steps = np.arange(1, len(result["rmse_per_step"]) + 1)
    axes[3].plot(steps, result["rmse_per_step"], c="k")
    for step in result["placement_steps"][1:]:
        axes[3].axvline(step, c="tab:orange", lw=0.6, alpha=0.6)
    axes[3].set(title="RMSE per step (orange: re-configurations)", xlabel="step", ylabel="RMSE")
    s = settings
    fig.suptitle(f"level {s['level']}, env {s['env_seed']}, seed {s['seed']}: {s['model']} + "
                 f"{s['trigger']} {s['trigger_param']:g}, {s['placer']} placer, {s['planner']} planner")
    fig.savefig(path, dpi=100)
    plt.close(fig)
