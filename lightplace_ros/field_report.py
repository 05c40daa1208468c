"""Field runs side by side: ``field_report.png`` (in the style of the paper's field figure),
``field_report.md`` and ``field_report.json`` (``lightplace field-report``).

The pure parts (reading and checking the runs, the table) are
``lightplace_ros.core.field.field_report``; they are re-exported here so that one import gives
the whole API::

    from lightplace_ros.field_report import load_field_runs, field_table, write_field_report
    runs = load_field_runs(folders)          # IncomparableRuns (a ValueError) for other rooms
    rows = field_table(runs)                 # one dict per run
    paths = write_field_report(runs, out_dir, title="...")

The figure: the desired map with its target lights; per run the light measured by its final
survey as the background (one colour scale for every map), its placed lights and, in a
rehearsal, the simulated unknown lights; and the point-based absolute error of every run as
box plots on one axis.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lightplace_ros.core.field.field_report import (FieldReportError, FieldRun,  # noqa: F401
                                                    IncomparableRuns, cells_note, field_table,
                                                    load_field_runs, table_markdown)

REPORT_FILES = {"figure": "field_report.png", "markdown": "field_report.md",
                "json": "field_report.json"}


def write_field_report(runs: list[FieldRun], out_dir, title: str = "Field runs") -> dict:
    """Write the figure, the Markdown and the JSON table of ``runs`` (from
    ``load_field_runs``) into ``out_dir`` (made if missing); returns {kind: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = field_table(runs)
    paths = {kind: out / name for kind, name in REPORT_FILES.items()}
    note = cells_note(runs)
    paths["markdown"].write_text(table_markdown(rows, title, note), encoding="utf-8")
    paths["json"].write_text(json.dumps({"title": title, "runs": rows, "note": note},
                                        indent=1) + "\n",
                             encoding="utf-8")
    field_report_figure(runs, rows, paths["figure"], title)
    return paths


def _measured_map(run: FieldRun) -> np.ndarray:
    values = np.full(run.world.free_cells.size, np.nan)
    cells = run.cells
    if cells:
        values[run.world.free_index[[c["cell"] for c in cells]]] = [c["measured"] for c in cells]
    return values


def field_report_figure(runs: list[FieldRun], rows: list[dict], path, title: str) -> None:
    """The figure of ``runs`` (their ``field_table`` rows) at ``path``."""
    from lightplace_ros.plots import _draw_obstacles, _grid_image, plt
    world = runs[0].world
    x0, y0, x1, y1 = world.bounds
    columns = 2
    map_rows = math.ceil(len(runs) / columns)
    fig = plt.figure(figsize=(5.2 * columns + 1.2, 4.6 * (1 + map_rows)), constrained_layout=True)
    grid = fig.add_gridspec(1 + map_rows, columns)
    measured = [_measured_map(run) for run in runs]
    vmax = max([float(np.max(runs[0].desired))] + [float(np.nanmax(m)) for m in measured
                                                    if np.isfinite(m).any()])
    style = dict(origin="lower", cmap="inferno", extent=(x0, x1, y0, y1), vmin=0, vmax=vmax)

    def frame(ax, heading):
        _draw_obstacles(ax, world)
        ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x (m)", ylabel="y (m)")
        ax.set_title(heading, fontsize=10)

    ax = fig.add_subplot(grid[0, 0])
    image = ax.imshow(_grid_image(world, runs[0].desired), **style)
    if len(runs[0].target_lights):
        ax.scatter(*runs[0].target_lights.T, marker="*", s=260, c="white", edgecolors="k",
                   zorder=5, label="target lights")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=8)
    frame(ax, "Desired light (the same for every run)")
    maps = [ax]

    box = fig.add_subplot(grid[0, 1])
    errors = [run.abs_errors for run in runs]
    labels = [f"{run.system}\n{run.level}" for run in runs]
    box.boxplot([e if e.size else [np.nan] for e in errors], showfliers=True)
    box.set_xticks(range(1, len(runs) + 1), labels, fontsize=8)
    best = min(range(len(rows)), key=lambda i: math.inf if rows[i]["rmse"] is None
               else rows[i]["rmse"])
    for i, row in enumerate(rows):
        if row["rmse"] is not None:
            box.annotate(f"RMSE {row['rmse']:.2f}", (i + 1, 1.0), xycoords=("data", "axes fraction"),
                         ha="center", va="bottom", fontsize=8,
                         fontweight="bold" if i == best else "normal")
    box.set_ylabel("|measured - desired| per surveyed cell")
    box.set_title("Point-based absolute error (lower is better)", fontsize=10, pad=16)
    box.grid(axis="y", alpha=0.3)

    for k, (run, row, values) in enumerate(zip(runs, rows, measured)):
        ax = fig.add_subplot(grid[1 + k // columns, k % columns])
        ax.imshow(_grid_image(world, values), **style)
        lights = np.asarray(run.result.get("configuration", {}).get("positions", []),
                            float).reshape(-1, 2)
        ax.scatter(*lights.T, marker="o", s=160, facecolors="none", edgecolors="red",
                   linewidths=2.0, zorder=5, label="placed lights")
        if run.unknown_lights is not None and len(run.unknown_lights):
            ax.scatter(*run.unknown_lights.T, marker="o", s=160, facecolors="none",
                       edgecolors="lime", linewidths=2.0, zorder=5, label="unknown lights")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8)
        stats = ("no cells measured" if row["rmse"] is None else
                 f"RMSE {row['rmse']:.2f}, median {row['median_abs_error']:.2f}, "
                 f"max {row['max_abs_error']:.2f}")
        frame(ax, f"{run.system}: {run.level}" + (" (rehearsal)" if run.rehearsal else "")
              + f"\n{stats}")
        maps.append(ax)
    fig.colorbar(image, ax=maps, shrink=0.6, label="light (model units): desired / measured")
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
