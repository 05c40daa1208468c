"""The rehearsed field study (``lightplace field-study``): the paper's four field runs (section
VI, Field Tests: the proposed system and the baseline, each in the room without unknown lights
and in the room with two) rehearsed over several run seeds, judged like the simulated studies.

A run is one ``lightplace rehearse`` child process (``--level``, ``--system``, ``--seed``,
``--steps``, ``--time-scale``, a survey budget or stride, ``--json``) in a ROS domain of its own
with localhost discovery, making its run folder under ``DIR/runs/<run key>/``. The room is the
level's with the params file's ``env_seed`` (the boxes, the desired map and the unknown lights),
the same for both systems; the run seed (start cell, every random stream) is varied, and the
two systems of one room and seed form a pair. Resumable: a run folder with its
``field_result.json`` is finished and kept; one without is continued with ``lightplace rehearse
--resume``; a run key with no folder starts anew. The study's settings are kept in
``DIR/study.json``; a later start with other settings in the same folder is refused.

The report (``write_report``): ``results.csv`` / ``results.json`` (one row per finished run,
the numbers of ``core.field.field_report.field_table``), the four runs of one seed side by side
(``lightplace_ros.field_report.write_field_report``: figure and table, in ``DIR/seed_<s>/``),
and ``summary.md``: every run, proposed over baseline per room on RMSE, median, upper quartile
and max |error| (the simulated studies' statistic, ``comparisons.compare_values``: the
improvement of the medians over seeds in %, with a paired 95 % bootstrap interval over seeds,
and the mean paired difference with its interval), and the paper's field claims as statements
that hold or fail (``field_claims``).

Engines: ``LocalRehearsals`` runs one rehearsal at a time on this machine (a rehearsal is a dozen
processes); ``ray_engine.RayEngine`` with ``field_task`` runs them as Ray tasks (every host
must see ``DIR``: the run folders are where the children write).
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from lightplace_ros.experiments.claims import _significant
from lightplace_ros.experiments.comparisons import (BOOTSTRAP_SAMPLES, Comparison,
                                                    compare_values, paired_interval)

SYSTEMS = ("proposed", "baseline")
#: the paper's two field rooms: level -> what it is
ROOMS = {"field-no-unknown": "no unknown lights, five configured",
         "field": "two unknown lights, four configured"}
#: the statistics of |measured - desired| over the surveyed cells compared (field_table's keys)
METRICS = {"rmse": "RMSE", "median_abs_error": "median", "upper_quartile_abs_error":
           "upper quartile", "max_abs_error": "max"}
#: "comparable median": the improvement of the medians lies within +-10 % of the baseline's
COMPARABLE_PERCENT = 10.0
STUDY_FILE = "study.json"
WALL_FILE = "wall_seconds.json"
RESULT_FILE = "field_result.json"
#: what the planner and the placer log when they pause the mission (``nodes/_pause.py``)
PAUSED = "mission paused"
#: seconds between looks at a running rehearsal's logs
WATCH_SECONDS = 5.0
#: pauses resumed in one start of a run before the study gives up on it (stops the child:
#: the folder stays, a re-run continues it)
MAX_RESUMES = 10
CSV_COLUMNS = ("key", "room", "system", "seed", "rmse", "median_abs_error",
               "upper_quartile_abs_error", "max_abs_error", "simulated_true_rmse",
               "cells_measured", "cells_unreached", "cells_skipped", "replacements",
               "resumed", "wall_seconds", "folder")


class StudyError(ValueError):
    """A study folder that cannot be used as asked (the message says why)."""


@dataclass(frozen=True)
class StudySettings:
    """What every run of a study shares (kept in ``study.json``)."""
    steps: int = 70
    time_scale: float = 20.0
    survey_budget: int = 0      # 0: every cell (the paper's survey)
    survey_stride: int = 1


@dataclass(frozen=True)
class FieldRunSpec:
    """One rehearsal of the study: a room, a system, a run seed, in the study folder ``out``."""
    room: str
    system: str
    seed: int
    settings: StudySettings
    out: str

    @property
    def key(self) -> str:
        return f"{self.room}_{self.system}_seed{self.seed}"

    @property
    def runs_dir(self) -> Path:
        return Path(self.out) / "runs" / self.key


def study_runs(settings: StudySettings, seeds: int, out) -> list[FieldRunSpec]:
    """Every run, seed by seed (seed 0's four runs first: a study stopped early has them)."""
    return [FieldRunSpec(room, system, seed, settings, str(out))
            for seed in range(seeds) for room in ROOMS for system in SYSTEMS]


def settled_settings(out: Path, requested: StudySettings, explicit: bool) -> StudySettings:
    """The settings of the study in ``out``: those saved there (a later start without settings
    flags continues it; with other ones StudyError), else ``requested``."""
    path = Path(out) / STUDY_FILE
    if not path.is_file():
        return requested
    try:
        saved = StudySettings(**json.loads(path.read_text(encoding="utf-8"))["settings"])
    except (ValueError, TypeError, KeyError) as exc:
        raise StudyError(f"{path} cannot be read ({exc}); move it away to start anew") from None
    if explicit and saved != requested:
        raise StudyError(f"{out} holds a study with other settings ({_describe(saved)}; asked: "
                         f"{_describe(requested)}): give no settings to continue it, or another "
                         f"--out")
    return saved


def save_settings(out: Path, settings: StudySettings, seeds: int) -> None:
    Path(out, STUDY_FILE).write_text(json.dumps({"settings": asdict(settings), "seeds": seeds},
                                                indent=1) + "\n", encoding="utf-8")


def saved_seeds(out: Path) -> int | None:
    path = Path(out) / STUDY_FILE
    try:
        return int(json.loads(path.read_text(encoding="utf-8"))["seeds"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _describe(s: StudySettings) -> str:
    survey = "every cell" if not s.survey_budget and s.survey_stride == 1 else \
        f"survey budget {s.survey_budget or '-'}, stride {s.survey_stride}"
    return f"{s.steps} steps, time scale {s.time_scale:g}, {survey}"


# --- the state of a run, from its folder ---------------------------------------------------
def run_state(spec: FieldRunSpec) -> tuple[str, Path | None]:
    """("finished", folder) when a run folder of ``spec`` has its result, ("stopped", the
    newest folder) when one was started (params.yaml and run.yaml written) but has none, else
    ("new", None)."""
    folders = sorted(p for p in spec.runs_dir.glob("rehearsal_*")
                     if (p / "params.yaml").is_file() and (p / "run.yaml").is_file())
    for folder in folders:
        if (folder / RESULT_FILE).is_file():
            return "finished", folder
    return ("stopped", folders[-1]) if folders else ("new", None)


def rehearse_command(spec: FieldRunSpec, state: str, folder: Path | None,
                     domain_id: int) -> list[str]:
    """The ``lightplace rehearse`` command line that starts (``new``) or continues
    (``stopped``) the run."""
    command = [sys.executable, "-m", "lightplace_ros.cli", "rehearse", "--json", "-q",
               "--domain-id", str(domain_id), "--discovery", "LOCALHOST"]
    if state == "stopped":
        return command + ["--resume", str(folder)]
    s = spec.settings
    command += ["--runs-dir", str(spec.runs_dir), "--level", spec.room, "--system", spec.system,
                "--seed", str(spec.seed), "--steps", str(s.steps),
                "--time-scale", f"{s.time_scale:g}"]
    if s.survey_budget:
        command += ["--survey-budget", str(s.survey_budget)]
    if s.survey_stride != 1:
        command += ["--survey-stride", str(s.survey_stride)]
    return command


def run_one(spec: FieldRunSpec) -> dict:
    """Start or continue the rehearsal of ``spec`` until it has its result -> its row.
    RuntimeError (with the child's last lines) when the child fails: the folder stays, a later
    start continues it."""
    from lightplace_ros.ros_env import pick_domain_id
    state, folder = run_state(spec)
    if state != "finished":
        spec.runs_dir.mkdir(parents=True, exist_ok=True)
        command = rehearse_command(spec, state, folder, pick_domain_id())
        log = spec.runs_dir / "rehearse.log"
        started = time.monotonic()
        domain_id = int(command[command.index("--domain-id") + 1])
        with open(log, "a", encoding="utf-8") as err:
            err.write(f"$ {' '.join(command)}\n")
            err.flush()
            child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=err, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
            try:
                seen, resumed = _pauses(spec), 0
                while child.poll() is None:
                    time.sleep(WATCH_SECONDS)
                    if _pauses(spec) > seen:        # a failed goal paused the mission
                        seen = _pauses(spec)
                        if resumed == MAX_RESUMES:
                            err.write(f"lightplace field-study: paused {resumed + 1} times; "
                                      f"stopping the run\n")
                            child.terminate()
                            break
                        resumed += 1
                        _resume_mission(domain_id, err)
                child.wait()
            except BaseException:
                child.terminate()      # Ctrl-C: the child stops its graph; the folder stays
                child.wait()
                raise
        _add_wall(spec, time.monotonic() - started)
        state, folder = run_state(spec)
        if child.returncode != 0 or state != "finished":
            tail = log.read_text(encoding="utf-8").strip().splitlines()[-5:]
            raise RuntimeError(f"{spec.key}: lightplace rehearse exited {child.returncode} "
                               f"({'; '.join(tail)}); run folder kept, a re-run continues it")
    return run_row(spec, folder)


def _resumes(spec: FieldRunSpec) -> int:
    """How often the study resumed the run's paused mission (its rehearse.log says)."""
    log = spec.runs_dir / "rehearse.log"
    return log.read_text(encoding="utf-8").count("the mission paused;") if log.is_file() else 0


def _pauses(spec: FieldRunSpec) -> int:
    """How many times the planner or the placer of the run paused the mission (their logs)."""
    return sum(path.read_text(encoding="utf-8", errors="replace").count(PAUSED)
               for name in ("planner", "placer")
               for path in spec.runs_dir.glob(f"rehearsal_*/logs/*/{name}.err"))


def _resume_mission(domain_id: int, err) -> None:
    """What the person rehearsing would do: ``lightplace resume`` (the same goal again)."""
    err.write(f"lightplace field-study: the mission paused; lightplace resume --domain-id "
              f"{domain_id}\n")
    err.flush()
    subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "resume", "--domain-id",
                    str(domain_id), "--timeout", "60"], stdout=err, stderr=err,
                   env={**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})


def field_task(spec: FieldRunSpec) -> dict:
    """``run_one`` in a Ray worker."""
    return run_one(spec)


def _add_wall(spec: FieldRunSpec, seconds: float) -> None:
    path = spec.runs_dir / WALL_FILE
    spent = json.loads(path.read_text()) if path.is_file() else []
    path.write_text(json.dumps(spent + [round(seconds, 1)]) + "\n")


def run_row(spec: FieldRunSpec, folder: Path) -> dict:
    """The results row of a finished run: field_table's numbers of its folder and the study's."""
    from lightplace_ros.core.field.field_report import field_table, load_field_runs
    run = load_field_runs([folder])[0]
    table = field_table([run])[0]
    wall = spec.runs_dir / WALL_FILE
    row = {"key": spec.key, "room": spec.room, "system": spec.system, "seed": spec.seed,
           **{name: table[name] for name in METRICS},
           "simulated_true_rmse": (run.result.get("summary") or {}).get("simulated_true_rmse"),
           "cells_measured": table["cells_measured"], "cells_unreached": table["cells_unreached"],
           "cells_skipped": len(run.result.get("skipped") or []),
           "replacements": table["replacements"],
           "resumed": _resumes(spec),
           "wall_seconds": sum(json.loads(wall.read_text())) if wall.is_file() else None,
           "folder": str(folder)}
    return row


# --- running ---------------------------------------------------------------------------------
class LocalRehearsals:
    """One rehearsal at a time on this machine (``runner.Engine``'s interface)."""

    def describe(self) -> str:
        return "one rehearsal at a time on this machine"

    def run(self, todo: list[FieldRunSpec], finished, log) -> None:
        for spec in todo:
            try:
                row = run_one(spec)
            except Exception as exc:  # noqa: BLE001 - a failed run is reported, the rest go on
                finished(spec, error=str(exc) if isinstance(exc, RuntimeError)
                         else traceback.format_exc())
            else:
                finished(spec, row)


@dataclass
class StudyReport:
    executed: int = 0
    skipped: int = 0
    failures: list = None
    wall_seconds: float = 0.0


def run_study(specs: list[FieldRunSpec], engine, bar, log) -> StudyReport:
    """Run every spec not finished yet on ``engine``; ``bar`` counts the runs done."""
    started = time.perf_counter()
    todo = [s for s in specs if run_state(s)[0] != "finished"]
    report = StudyReport(skipped=len(specs) - len(todo), failures=[])

    def finished(spec, row=None, error=None):
        if error is None:
            report.executed += 1
        else:
            report.failures.append((spec.key, error))
            log(f"lightplace field-study: run failed: {error}")
        bar.update(1)

    if todo:
        engine.run(todo, finished, log)
    report.wall_seconds = time.perf_counter() - started
    return report


def finished_rows(specs: list[FieldRunSpec]) -> list[dict]:
    """The rows of the finished runs of ``specs``, in their order."""
    return [run_row(s, folder) for s in specs
            for state, folder in [run_state(s)] if state == "finished"]


# --- comparisons and claims (pure: rows in, numbers out) -------------------------------------
@dataclass(frozen=True)
class FieldComparison:
    """Proposed over baseline in one room on one metric, over the seeds where both finished."""
    room: str
    metric: str
    proposed: float           # mean over the paired seeds
    baseline: float
    difference: float         # mean of proposed - baseline (negative: proposed lower)
    difference_low: float
    difference_high: float
    improvement: Comparison   # the simulated studies' statistic, in %

    @property
    def pairs(self) -> int:
        return self.improvement.pairs


def compare_room(rows: list[dict], room: str, metric: str) -> FieldComparison:
    """Proposed over baseline in ``room`` on ``metric``, paired by seed."""
    by = {(r["system"], r["seed"]): r[metric] for r in rows
          if r["room"] == room and r.get(metric) is not None}
    seeds = sorted(s for (system, s) in by if system == "proposed" and ("baseline", s) in by)
    p = np.array([by["proposed", s] for s in seeds], dtype=float)
    b = np.array([by["baseline", s] for s in seeds], dtype=float)
    improvement = compare_values(np.zeros(len(seeds), dtype=int), p, b)
    if not seeds:
        nan = float("nan")
        return FieldComparison(room, metric, nan, nan, nan, nan, nan, improvement)
    low, high = paired_interval(len(seeds), lambda idx: float(np.mean(p[idx] - b[idx])))
    return FieldComparison(room, metric, float(p.mean()), float(b.mean()),
                           float(np.mean(p - b)), low, high, improvement)


@dataclass(frozen=True)
class FieldClaim:
    claim: str
    room: str
    finding: str
    verdict: str     # "holds", "fails" or "no data"


def _lower(c: FieldComparison, claim: str) -> FieldClaim:
    """"proposed has a lower <metric>": holds when the improvement's paired interval lies
    above zero (the simulated studies' rule, ``claims._significant``)."""
    if not c.pairs:
        return FieldClaim(claim, c.room, "no pair of finished runs", "no data")
    return FieldClaim(claim, c.room, f"{_finding(c)}", "holds" if _significant(c.improvement)
                      else "fails")


def _comparable(c: FieldComparison, claim: str) -> FieldClaim:
    """"comparable <metric>": holds when the improvement lies within +-COMPARABLE_PERCENT."""
    if not c.pairs:
        return FieldClaim(claim, c.room, "no pair of finished runs", "no data")
    ok = abs(c.improvement.estimate) <= COMPARABLE_PERCENT
    return FieldClaim(claim, c.room, f"{_finding(c)}", "holds" if ok else "fails")


def _finding(c: FieldComparison) -> str:
    return (f"{METRICS[c.metric]} proposed {c.proposed:.2f} vs baseline {c.baseline:.2f}: "
            f"improvement {c.improvement.text()}, difference {c.difference:+.2f} "
            f"[{c.difference_low:+.2f}, {c.difference_high:+.2f}] over {c.pairs} seed(s)")


def field_claims(rows: list[dict]) -> list[FieldClaim]:
    """The paper's field claims (section VI, Field Tests) on the finished runs' rows:
    (i) without unknown lights the proposed system has a lower error (RMSE) than the baseline;
    (ii) with two unknown lights it has a lower upper-quartile and a lower maximum error, and
    a comparable median error."""
    none, two = "field-no-unknown", "field"
    return [
        _lower(compare_room(rows, none, "rmse"),
               "(i) no unknown lights: proposed has lower error (RMSE) than baseline"),
        _lower(compare_room(rows, two, "upper_quartile_abs_error"),
               "(ii) two unknown lights: proposed has lower upper-quartile error"),
        _lower(compare_room(rows, two, "max_abs_error"),
               "(ii) two unknown lights: proposed has lower maximum error"),
        _comparable(compare_room(rows, two, "median_abs_error"),
                    "(ii) two unknown lights: comparable median error"),
    ]


# --- the report ------------------------------------------------------------------------------
def write_results(out: Path, rows: list[dict]) -> tuple[Path, Path]:
    csv_path, json_path = Path(out) / "results.csv", Path(out) / "results.json"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows({k: row.get(k) for k in CSV_COLUMNS} for row in rows)
    json_path.write_text(json.dumps({"runs": rows}, indent=1) + "\n", encoding="utf-8")
    return csv_path, json_path


def seed_report(out: Path, rows: list[dict]) -> tuple[int, dict] | None:
    """``lightplace field-report``'s figure and table of the four runs of the lowest seed that
    has all four finished (else of the seed with the most finished), in ``out/seed_<s>/``:
    (seed, {kind: path}), or None without a finished run."""
    by_seed: dict[int, list[dict]] = {}
    for row in rows:
        by_seed.setdefault(row["seed"], []).append(row)
    if not by_seed:
        return None
    seed = min(by_seed, key=lambda s: (-len(by_seed[s]), s))
    finished = len(by_seed[seed])
    from lightplace_ros.core.field.field_report import load_field_runs
    from lightplace_ros.field_report import write_field_report
    order = sorted(by_seed[seed], key=lambda r: (list(ROOMS).index(r["room"]),
                                                 SYSTEMS.index(r["system"])))
    runs = load_field_runs([r["folder"] for r in order])
    whole = len(ROOMS) * len(SYSTEMS)
    return seed, write_field_report(runs, Path(out) / f"seed_{seed}", title=(
        f"Rehearsed field runs, seed {seed}" + ("" if finished == whole else
                                                f" ({finished} of {whole} runs finished)")))


def _num(value, spec=".2f") -> str:
    return "-" if value is None or not np.isfinite(value) else format(value, spec)


def summary_markdown(settings: StudySettings, seeds: int, rows: list[dict],
                     seed_files: tuple[int, dict] | None, out: Path) -> str:
    from lightplace_ros.experiments.summary import machine
    total = len(ROOMS) * len(SYSTEMS) * seeds
    wall = [r["wall_seconds"] for r in rows if r.get("wall_seconds") is not None]
    lines = ["# Rehearsed field study (paper section VI, Field Tests)", "",
             f"The paper's four field runs (proposed and baseline, each in the room with no "
             f"unknown lights and in the room with two) rehearsed with `lightplace rehearse` "
             f"against the stand-ins, over run seeds 0..{seeds - 1}: {_describe(settings)}. "
             f"{len(rows)} of {total} runs finished"
             + (f", {sum(wall) / 3600:.2f} h of rehearsal wall time (mean "
                f"{np.mean(wall) / 60:.1f} min a run)" if wall else "") + ".", "",
             "Rooms (level, the params file's env_seed: the same boxes and desired map in both): "
             + "; ".join(f"`{room}` ({what})" for room, what in ROOMS.items()) + ". Errors: "
             "|measured - desired| over the surveyed cells (model units), measured by the "
             "rehearsal's survey (the simulated lux sensor, noise std 1), per run its RMSE, "
             "median, upper quartile and max. Resumed: how often a failed goal paused the mission "
             "and the study called `lightplace resume`, as the person rehearsing would.", "", f"Machine: {machine()}.", ""]
    if seed_files:
        seed, paths = seed_files
        rel = {k: os.path.relpath(p, out) for k, p in paths.items()}
        lines += [f"## The runs of seed {seed}", "",
                  f"![field runs of seed {seed}]({rel['figure']})", "",
                  f"Its table (`lightplace field-report`'s): `{rel['markdown']}` in the study "
                  f"folder; the same numbers per run are below.", ""]
    lines += ["## Every run", "",
              "| room | system | seed | RMSE | median | upper quartile | max | simulated true "
              "RMSE | cells measured | unreached | skipped | re-configurations | resumed | wall |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['room']} | {r['system']} | {r['seed']} | " + " | ".join(
            _num(r[m]) for m in METRICS) + f" | {_num(r.get('simulated_true_rmse'))} | "
            f"{r['cells_measured']} | {r['cells_unreached']} | {r['cells_skipped']} | "
            f"{r['replacements']} | {r.get('resumed', 0)} | {_num((r.get('wall_seconds') or float('nan')) / 60, '.1f')}"
            " min |")
    lines += ["", "## Proposed vs baseline per room", "",
              "Improvement: the simulated studies' statistic, 100 (baseline - proposed) / "
              "baseline on the medians over seeds, with a paired 95 % bootstrap interval over "
              f"seeds ({BOOTSTRAP_SAMPLES} resamples); difference: the mean over seeds of "
              "proposed - baseline (negative: proposed lower), with its paired interval. With "
              "one or two seeds the intervals say little.", "",
              "| room | metric | proposed | baseline | difference [95 % CI] | improvement "
              "[95 % CI] | seeds |", "|---|---|---|---|---|---|---|"]
    for room in ROOMS:
        for metric, label in METRICS.items():
            c = compare_room(rows, room, metric)
            lines.append(f"| {room} | {label} | {_num(c.proposed)} | {_num(c.baseline)} | "
                         f"{_num(c.difference, '+.2f')} [{_num(c.difference_low, '+.2f')}, "
                         f"{_num(c.difference_high, '+.2f')}] | {c.improvement.text()} | "
                         f"{c.pairs} |")
    lines += ["", "## Paper field claims", "",
              "A claim of a lower error holds when the improvement's paired 95 % interval lies "
              "above zero (the simulated studies' rule); \"comparable\" holds when the "
              f"improvement lies within +-{COMPARABLE_PERCENT:g} % of the baseline's. Otherwise "
              "it fails.", "", "| claim | room | finding | verdict |", "|---|---|---|---|"]
    lines += [f"| {c.claim} | {c.room} | {c.finding} | {c.verdict} |" for c in field_claims(rows)]
    return "\n".join(lines) + "\n"


def write_report(out: Path, settings: StudySettings, seeds: int,
                 specs: list[FieldRunSpec]) -> dict:
    """results.csv/json, the seed figure and table, summary.md from the finished runs."""
    rows = finished_rows(specs)
    csv_path, json_path = write_results(out, rows)
    seed_files = seed_report(out, rows)
    summary = Path(out) / "summary.md"
    summary.write_text(summary_markdown(settings, seeds, rows, seed_files, Path(out)),
                       encoding="utf-8")
    files = {"summary": summary, "csv": csv_path, "json": json_path}
    if seed_files:
        files.update({f"seed_{k}": p for k, p in seed_files[1].items()})
    return {"rows": rows, "files": files}
