"""The ``lightplace`` command as a user meets it: bad input fails early with one line, and the
conventions hold (--version, defaults in --help, valid --json, progress, run folders, Ctrl-C).

The bad-input cases all fail before any work starts, so they are cheap: they run
concurrently, each in a process forked from one that has imported the commands (a module
fixture; test/fork_runner.py), and each case then checks its own outcome. The other tests run
the real console script.
"""
from __future__ import annotations

import fcntl
import json
import os
import pty
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from fork_runner import run_in_forks

#: the bad-input cases take ~1 s of CPU each (most import numpy, scipy and gtsam); on a machine
#: shared with other jobs their setup can take minutes of wall time
pytestmark = pytest.mark.timeout(1200)

LIGHTPLACE = str(Path(sys.executable).parent / "lightplace")
SAMPLE_BAG = str(Path(__file__).resolve().parent.parent / "bags" / "level_a_12_steps.mcap")
USAGE, RUNTIME = 2, 1

_LEVEL = "n_obstacles: 2\nn_unknown_lights: 3\nn_target_lights: 2\nn_configured_lights: 2\n"
#: files the cases refer to as {name}, written into a temporary folder
FILES = {
    "grid_int.yaml": _LEVEL + "grid: 13\n",
    "grid_text.yaml": _LEVEL + "grid: [13, x]\n",
    "grid_huge.yaml": _LEVEL + "grid: [400, 400]\n",
    "spacing_text.yaml": _LEVEL + "spacing: abc\n",
    "unknown_field.yaml": _LEVEL + "colour: red\n",
    "missing_field.yaml": "n_obstacles: 2\n",
    "negative_count.yaml": "n_obstacles: -2\nn_unknown_lights: 3\nn_target_lights: 1\nn_configured_lights: 2\n",
    "empty.yaml": "",
    "list.yaml": "- 1\n- 2\n",
    "broken.yaml": "grid: [13, 13\n",
    "obstacle_outside.yaml": _LEVEL + "obstacles:\n  - {box: [50, 1, 0.5, 0.5]}\n  - {box: [1, 1, 0.5, 0.5]}\n",
    "graph_no_name.yaml": "nodes:\n  - {module: lightplace_ros.nodes.smoke_talker}\n",
    "graph_string_node.yaml": "nodes:\n  - talker\n",
    "graph_unknown_key.yaml": "nodes:\n  - {name: a, module: m, colour: red}\n",
    "graph_no_module.yaml": "nodes:\n  - {name: a}\n",
    "graph_bad_name.yaml": "nodes:\n  - {name: 'my node', module: m}\n",
    "graph_no_params_file.yaml": "nodes:\n  - {name: a, module: m, params_file: nowhere.yaml}\n",
    "graph_parameters_int.yaml": "nodes:\n  - {name: a, module: m, parameters: 3}\n",
    "graph_empty.yaml": "nodes: []\n",
    "graph_broken.yaml": "nodes: [\n",
    "graph_twice.yaml": "nodes:\n  - {name: a, module: m}\n  - {name: a, module: m}\n",
    "readings_empty.csv": "distance_m,reading\n",
    "readings_columns.csv": "metres,value\n1,2\n",
    "readings_text.csv": "distance_m,reading\n1.0,bright\n",
    "readings_blank.csv": "distance_m,reading\n1.0,\n",
    "not_a_bag.mcap": "just text\n",
    "plain.txt": "text\n",
}
BINARY = "binary.bin"

#: (case id, argv with {folder} for the files above, exit code, text the one line must name)
CASES = [
    # the command itself
    ("no-command", [], USAGE, "COMMAND"),
    ("unknown-command", ["fly"], USAGE, "'fly'"),
    ("unknown-flag", ["mission", "--speed", "3"], USAGE, "--speed"),
    # mission flags
    ("mission-steps-zero", ["mission", "--steps", "0"], USAGE, "--steps"),
    ("mission-steps-text", ["mission", "--steps", "many"], USAGE, "'many'"),
    ("mission-env-seed-negative", ["mission", "--env-seed", "-3"], USAGE, "--env-seed"),
    ("mission-seed-negative", ["mission", "--seed", "-1"], USAGE, "--seed"),
    ("mission-model", ["mission", "--model", "kalman"], USAGE, "'kalman'"),
    ("mission-trigger", ["mission", "--trigger", "sometimes"], USAGE, "'sometimes'"),
    ("mission-first-with-param", ["mission", "--trigger", "first", "--trigger-param", "7"], USAGE, "--trigger-param 7"),
    ("mission-every-fraction", ["mission", "--trigger", "every", "--trigger-param", "2.5"], USAGE, "2.5"),
    ("mission-logprob-below-one", ["mission", "--trigger-param", "0.5"], USAGE, "0.5"),
    ("mission-brightness-big", ["mission", "--fixed-brightness", "1.5"], USAGE, "1.5"),
    # level files, through mission, graph and scenario
    ("mission-level-unknown", ["mission", "--level", "Z"], USAGE, "'Z'"),
    ("mission-level-missing-file", ["mission", "--level", "{folder}/nowhere.yaml"], USAGE, "nowhere.yaml"),
    ("mission-level-grid-int", ["mission", "--level", "{folder}/grid_int.yaml"], USAGE, "grid"),
    ("mission-level-grid-text", ["mission", "--level", "{folder}/grid_text.yaml"], USAGE, "'x'"),
    ("mission-level-grid-huge", ["mission", "--level", "{folder}/grid_huge.yaml"], USAGE, "400x400"),
    ("mission-level-spacing-text", ["mission", "--level", "{folder}/spacing_text.yaml"], USAGE, "'abc'"),
    ("mission-level-unknown-field", ["mission", "--level", "{folder}/unknown_field.yaml"], USAGE, "colour"),
    ("mission-level-missing-field", ["mission", "--level", "{folder}/missing_field.yaml"], USAGE, "n_target_lights"),
    ("mission-level-negative-count", ["mission", "--level", "{folder}/negative_count.yaml"], USAGE, "-2"),
    ("mission-level-empty", ["mission", "--level", "{folder}/empty.yaml"], USAGE, "empty"),
    ("mission-level-broken-yaml", ["mission", "--level", "{folder}/broken.yaml"], USAGE, "YAML"),
    ("mission-level-binary", ["mission", "--level", "{folder}/" + BINARY], USAGE, "not a text file"),
    ("mission-level-obstacle-outside", ["mission", "--level", "{folder}/obstacle_outside.yaml"], USAGE, "entry 1"),
    # graph
    ("graph-seed-negative", ["graph", "--seed", "-1"], USAGE, "--seed"),
    ("graph-timeout-zero", ["graph", "--timeout", "0"], USAGE, "--timeout"),
    ("graph-timeout-inf", ["graph", "--timeout", "inf"], USAGE, "'inf'"),
    ("graph-figure-missing-folder", ["graph", "--figure", "{folder}/no/such/dir/m.png"], USAGE, "m.png"),
    ("graph-figure-extension", ["graph", "--figure", "{folder}/m.xyz"], USAGE, "m.xyz"),
    ("graph-figure-no-extension", ["graph", "--figure", "{folder}/fig"], USAGE, "fig"),
    ("graph-figure-unwritable", ["graph", "--figure", "/proc/lightplace_mission.png"], USAGE, "/proc/lightplace_mission.png"),
    ("graph-record-extension", ["graph", "--record", "{folder}/run.bag"], USAGE, "run.bag"),
    ("graph-domain-id-big", ["graph", "--domain-id", "999"], USAGE, "'999'"),
    ("graph-run-dir-is-file", ["graph", "--run-dir", "{folder}/plain.txt"], USAGE, "plain.txt"),
    # scenario
    ("scenario-output-extension", ["scenario", "-o", "{folder}/s.txt"], USAGE, "s.txt"),
    ("scenario-output-unwritable", ["scenario", "-o", "/proc/lightplace_scenario.png"], USAGE, "/proc/lightplace_scenario.png"),
    ("scenario-old-seed-flag", ["scenario", "--run-seed", "3"], USAGE, "--run-seed"),
    ("scenario-level-grid-huge", ["scenario", "--level", "{folder}/grid_huge.yaml"], USAGE, "400x400"),
    # bench
    ("bench-only-unknown", ["bench", "--only", "gpu"], USAGE, "'gpu'"),
    ("bench-only-empty", ["bench", "--only"], USAGE, "--only"),
    # launch and smoke
    ("launch-missing-file", ["launch", "{folder}/nowhere.yaml"], USAGE, "nowhere.yaml"),
    ("launch-no-name", ["launch", "{folder}/graph_no_name.yaml"], USAGE, "name"),
    ("launch-string-node", ["launch", "{folder}/graph_string_node.yaml"], USAGE, "'talker'"),
    ("launch-unknown-key", ["launch", "{folder}/graph_unknown_key.yaml"], USAGE, "colour"),
    ("launch-no-module", ["launch", "{folder}/graph_no_module.yaml"], USAGE, "'a'"),
    ("launch-bad-name", ["launch", "{folder}/graph_bad_name.yaml"], USAGE, "'my node'"),
    ("launch-no-params-file", ["launch", "{folder}/graph_no_params_file.yaml"], USAGE, "nowhere.yaml"),
    ("launch-parameters-int", ["launch", "{folder}/graph_parameters_int.yaml"], USAGE, "parameters"),
    ("launch-empty", ["launch", "{folder}/graph_empty.yaml"], USAGE, "nodes"),
    ("launch-broken-yaml", ["launch", "{folder}/graph_broken.yaml"], USAGE, "YAML"),
    ("launch-twice", ["launch", "{folder}/graph_twice.yaml"], USAGE, "unique"),
    ("launch-binary", ["launch", "{folder}/" + BINARY], USAGE, "not a text file"),
    ("launch-domain-id-big", ["launch", "{folder}/graph_twice.yaml", "--domain-id", "999"], USAGE, "'999'"),
    ("launch-domain-id-negative", ["launch", "{folder}/graph_twice.yaml", "--domain-id", "-1"], USAGE, "'-1'"),
    ("launch-discovery", ["launch", "{folder}/graph_twice.yaml", "--discovery", "WIDE"], USAGE, "'WIDE'"),
    ("launch-timeout-zero", ["launch", "{folder}/graph_twice.yaml", "--timeout", "0"], USAGE, "'0'"),
    ("smoke-timeout-zero", ["smoke", "--timeout", "0"], USAGE, "--timeout"),
    ("smoke-timeout-negative", ["smoke", "--timeout", "-1"], USAGE, "'-1'"),
    ("smoke-domain-id", ["smoke", "--domain-id", "300"], USAGE, "'300'"),
    # record
    ("record-no-output", ["record"], USAGE, "--output"),
    ("record-output-extension", ["record", "-o", "{folder}/run.txt"], USAGE, "run.txt"),
    ("record-output-missing-folder", ["record", "-o", "{folder}/no/run.mcap"], USAGE, "run.mcap"),
    ("record-flush-zero", ["record", "-o", "{folder}/run.mcap", "--flush-period", "0"], USAGE, "--flush-period"),
    # replay and bag-info
    ("replay-missing-bag", ["replay", "{folder}/nowhere.mcap"], RUNTIME, "nowhere.mcap"),
    ("replay-rate-zero", ["replay", SAMPLE_BAG, "--rate", "0"], USAGE, "--rate"),
    ("replay-model-unknown", ["replay", SAMPLE_BAG, "--rebuild-belief", "--model", "foo"], USAGE, "'foo'"),
    ("replay-level-unknown", ["replay", SAMPLE_BAG, "--rebuild-belief", "--level", "Z"], USAGE, "'Z'"),
    ("replay-level-mismatch", ["replay", SAMPLE_BAG, "--rebuild-belief", "--level", "B"], RUNTIME, "level B"),
    ("replay-model-differs", ["replay", SAMPLE_BAG, "--rebuild-belief", "--model", "gp"], RUNTIME, "differ"),
    ("replay-override-without-rebuild", ["replay", SAMPLE_BAG, "--level", "B"], USAGE, "--level"),
    ("bag-info-missing", ["bag-info", "{folder}/nowhere.mcap"], RUNTIME, "nowhere.mcap"),
    ("bag-info-not-a-bag", ["bag-info", "{folder}/not_a_bag.mcap"], RUNTIME, "not_a_bag.mcap"),
    ("bag-info-binary", ["bag-info", "{folder}/" + BINARY], RUNTIME, BINARY),
    ("bag-info-folder", ["bag-info", "{folder}"], RUNTIME, "{folder}"),
    # calibrate
    ("calibrate-missing", ["calibrate", "{folder}/nowhere.csv"], USAGE, "nowhere.csv"),
    ("calibrate-empty", ["calibrate", "{folder}/readings_empty.csv"], RUNTIME, "no readings"),
    ("calibrate-columns", ["calibrate", "{folder}/readings_columns.csv"], RUNTIME, "distance_m"),
    ("calibrate-text-value", ["calibrate", "{folder}/readings_text.csv"], RUNTIME, "'bright'"),
    ("calibrate-blank-value", ["calibrate", "{folder}/readings_blank.csv"], RUNTIME, "reading"),
    ("calibrate-binary", ["calibrate", "{folder}/" + BINARY], RUNTIME, "not a CSV text file"),
    ("calibrate-params-missing", ["calibrate", "{folder}/readings_text.csv", "--params", "{folder}/nowhere.yaml"], USAGE, "nowhere.yaml"),
    ("calibrate-level-file-missing", ["calibrate", "{folder}/readings_text.csv", "--level-file", "{folder}/none.yaml"], USAGE, "none.yaml"),
    # operator
    ("operator-params-missing", ["operator", "--params-file", "{folder}/nowhere.yaml"], USAGE, "nowhere.yaml"),
    ("operator-params-binary", ["operator", "--params-file", "{folder}/" + BINARY], USAGE, "not a text file"),
    ("operator-params-broken", ["operator", "--params-file", "{folder}/broken.yaml"], USAGE, "YAML"),
    ("operator-params-list", ["operator", "--params-file", "{folder}/list.yaml"], USAGE, "mapping"),
    ("operator-bad-param", ["operator", "-p", "response_timeout"], USAGE, "'response_timeout'"),
    ("operator-bad-name", ["operator", "--name", "my operator"], USAGE, "'my operator'"),
    # field, rehearse, resume
    ("field-params-missing", ["field", "--params-file", "{folder}/nowhere.yaml"], USAGE, "nowhere.yaml"),
    ("field-params-broken", ["field", "--params-file", "{folder}/broken.yaml"], USAGE, "YAML"),
    ("field-runs-dir-is-file", ["field", "--runs-dir", "{folder}/plain.txt"], USAGE, "plain.txt"),
    ("field-part", ["field", "--part", "arm"], USAGE, "'arm'"),
    ("field-steps-zero", ["field", "--steps", "0"], USAGE, "--steps"),
    ("field-resume-not-a-run", ["field", "--resume", "{folder}"], USAGE, "not a field run folder"),
    ("field-resume-missing", ["field", "--resume", "{folder}/no/run"], USAGE, "not a field run folder"),
    ("field-resume-with-steps", ["field", "--resume", "{folder}", "--steps", "3"], USAGE, "--steps"),
    ("field-domain-id-big", ["field", "--domain-id", "999"], USAGE, "'999'"),
    ("rehearse-time-scale-zero", ["rehearse", "--time-scale", "0"], USAGE, "--time-scale"),
    ("rehearse-time-scale-big", ["rehearse", "--time-scale", "50"], USAGE, "--time-scale"),
    ("rehearse-operator", ["rehearse", "--operator", "robot"], USAGE, "'robot'"),
    ("rehearse-sensor-noise-negative", ["rehearse", "--sensor-noise", "-1"], USAGE, "--sensor-noise"),
    ("resume-domain-id-big", ["resume", "--domain-id", "999"], USAGE, "'999'"),
    # config, field-report, field-study
    ("config-dir-is-file", ["config", "init", "--config-dir", "{folder}/plain.txt"], USAGE, "plain.txt"),
    ("field-report-no-result", ["field-report", "{folder}", "--out", "{folder}/report"], USAGE,
     "no field_result.json"),
    ("field-report-no-folder", ["field-report", "--out", "{folder}/report"], USAGE, "run_folder"),
    ("field-study-seeds-zero", ["field-study", "--seeds", "0", "--out", "{folder}/study"], USAGE, "--seeds"),
    ("field-study-time-scale-big", ["field-study", "--time-scale", "25", "--out", "{folder}/study"],
     USAGE, "--time-scale"),
    ("resume-timeout-zero", ["resume", "--timeout", "0"], USAGE, "--timeout"),
    # experiment
    ("experiment-study", ["experiment", "everything", "--out", "{folder}/exp"], USAGE, "'everything'"),
    ("experiment-no-out", ["experiment", "model"], USAGE, "--out"),
    ("experiment-workers-zero", ["experiment", "model", "--out", "{folder}/exp", "--workers", "0"], USAGE, "--workers"),
    ("experiment-workers-negative", ["experiment", "model", "--out", "{folder}/exp", "--workers", "-1"], USAGE, "'-1'"),
    ("experiment-envs-zero", ["experiment", "model", "--out", "{folder}/exp", "--envs", "0"], USAGE, "--envs"),
    ("experiment-seeds-text", ["experiment", "model", "--out", "{folder}/exp", "--seeds", "few"], USAGE, "'few'"),
    ("experiment-steps-zero", ["experiment", "model", "--out", "{folder}/exp", "--steps", "0"], USAGE, "--steps"),
    ("experiment-out-is-file", ["experiment", "model", "--out", "{folder}/plain.txt"], USAGE, "plain.txt"),
]


def run_lightplace(argv, timeout=300, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([LIGHTPLACE, *argv], capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, **kwargs)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli_inputs")
    for name, text in FILES.items():
        (path / name).write_text(text)
    (path / BINARY).write_bytes(bytes(range(256)) * 4)
    return path


@pytest.fixture(scope="module")
def outcomes(folder, tmp_path_factory) -> dict[str, dict]:
    """Every case run once, several at a time, each in a process forked from one that has
    imported the commands (test/fork_runner.py: a case costs a fork, not ~1 s of imports)."""
    cases_dir = tmp_path_factory.mktemp("cli_cases")
    cases = []
    for index, (name, argv, _, _) in enumerate(CASES):
        cwd = cases_dir / str(index)
        cwd.mkdir()
        cases.append({"name": name, "argv": [a.replace("{folder}", str(folder)) for a in argv],
                      "cwd": str(cwd), "timeout": 60.0})
    return run_in_forks(cases)


def test_at_least_80_cases_across_every_subcommand():
    from lightplace_ros.cli import SUBCOMMANDS
    covered = {argv[0] for _, argv, _, _ in CASES if argv}
    assert set(SUBCOMMANDS) <= covered
    assert len(CASES) >= 80 and len({name for name, *_ in CASES}) == len(CASES)


@pytest.mark.parametrize("name, argv, code, names", CASES, ids=[c[0] for c in CASES])
def test_bad_input_fails_with_one_line(outcomes, folder, name, argv, code, names):
    proc = outcomes[name]
    assert proc["code"] is not None, f"still running after 60 s: {proc['stderr'][-500:]}"
    lines = proc["stderr"].splitlines()
    assert "Traceback" not in proc["stderr"] + proc["stdout"]
    assert proc["code"] == code, proc["stderr"]
    assert len(lines) == 1, proc["stderr"]
    command = f"lightplace {argv[0]}:" if argv and argv[0] != "fly" else "lightplace:"
    assert lines[0].startswith(command), lines[0]
    assert names.replace("{folder}", str(folder)) in lines[0]
    if code == USAGE:
        assert proc["stdout"] == "", "a usage error stops before any work"


def test_debug_shows_the_traceback():
    proc = run_lightplace(["mission", "--level", "Z", "--debug"])
    assert proc.returncode == USAGE
    assert "Traceback" in proc.stderr and proc.stderr.rstrip().endswith("and no such file")


def test_version_and_defaults_in_help():
    version = run_lightplace(["--version"])
    assert version.returncode == 0 and re.fullmatch(r"lightplace \d+\.\d+\.\d+\n", version.stdout)
    assert "--version" in run_lightplace(["--help"]).stdout
    graph = run_lightplace(["graph", "--help"])
    assert graph.returncode == 0
    help_text = " ".join(graph.stdout.split())
    for default in ("(default: A)", "(default: 1)", "(default: 100)", "(default: mission.png",
                    "(default: 3600.0)", "-v, --verbose", "-q, --quiet", "--keep-run-dir"):
        assert default in help_text


def test_broken_pipe_ends_quietly():
    proc = subprocess.Popen([LIGHTPLACE, "bag-info", SAMPLE_BAG, "-v"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 128 + signal.SIGPIPE
    assert err == ""


def _terminal_until(primary: int, pattern: str | None, timeout: float) -> str:
    """Read a pseudo-terminal until ``pattern`` appears in what it showed, or (None) until
    the command closes it."""
    shown = b""
    deadline = time.monotonic() + timeout
    while pattern is None or not re.search(pattern, shown.decode(errors="replace")):
        ready, _, _ = select.select([primary], [], [], max(0.0, deadline - time.monotonic()))
        if not ready:
            raise TimeoutError(f"{pattern!r} not shown within {timeout} s: {shown!r}")
        try:
            chunk = os.read(primary, 4096)
        except OSError:  # the command exited and closed its side
            chunk = b""
        if not chunk:
            break
        shown += chunk
    return shown.decode(errors="replace")


def _on_terminal(argv: list[str]) -> tuple[subprocess.Popen, int]:
    """Start ``lightplace argv`` with stderr on a pseudo-terminal (so it draws progress bars);
    the process and the terminal's reading end."""
    primary, secondary = pty.openpty()
    # a terminal of 24 x 120 characters: tqdm draws nothing on a terminal without a width
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    proc = subprocess.Popen([LIGHTPLACE, *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=secondary, text=True)
    os.close(secondary)
    return proc, primary


def test_ctrl_c_on_a_mission_exits_130_with_one_line():
    proc, primary = _on_terminal(["mission", "--steps", "100", "--json"])
    try:
        _terminal_until(primary, r"mission: +\d+%", timeout=120)   # the bar: the mission runs
        proc.send_signal(signal.SIGINT)
        shown = _terminal_until(primary, None, timeout=60)
    finally:
        os.close(primary)
    assert proc.wait(timeout=60) == 130
    assert "Traceback" not in shown
    assert shown.strip().splitlines()[-1].strip() == "lightplace mission: interrupted"
    assert proc.stdout.read() == ""


@pytest.mark.graph       # lightplace graph in a subprocess
def test_graph_on_a_terminal_shows_progress_and_cleans_its_run_folder(tmp_path):
    """A 2-step graph mission with stderr on a terminal: a progress bar, the summary and the
    figure, and its temporary run folder (printed) removed at the end."""
    figure = tmp_path / "m.png"
    proc, primary = _on_terminal(["graph", "--steps", "2", "--figure", str(figure)])
    try:
        shown = _terminal_until(primary, None, timeout=240)
    finally:
        os.close(primary)
    out = proc.stdout.read()
    assert proc.wait(timeout=60) == 0, shown
    assert re.search(r"graph: +\d+%\|.*\| [0-2]/2 \[", shown), shown
    run_dir = re.search(r"run folder (\S+)", shown).group(1)
    assert not Path(run_dir).exists()
    assert "final RMSE" in out and figure.is_file()


@pytest.mark.graph       # lightplace graph in a subprocess
def test_ctrl_c_on_a_graph_stops_its_nodes_and_exits_130():
    proc, primary = _on_terminal(["graph", "--steps", "100", "--figure", ""])
    try:
        shown = _terminal_until(primary, r"graph: +\d+%\|.*\| [1-9]\d*/100", timeout=240)
        run_dir = re.search(r"run folder (\S+)", shown).group(1)
        proc.send_signal(signal.SIGINT)
        shown += _terminal_until(primary, None, timeout=60)
    finally:
        os.close(primary)
    assert proc.wait(timeout=60) == 130
    assert "Traceback" not in shown
    assert shown.strip().splitlines()[-1].strip() == "lightplace graph: interrupted"
    assert not Path(run_dir).exists(), "the temporary run folder is removed"
    nodes = subprocess.run(["pgrep", "-f", f"result_file:={run_dir}"], capture_output=True)
    assert nodes.returncode == 1, "no node of the run is left"


@pytest.mark.graph
def test_graph_in_a_reused_run_folder_runs_a_new_mission(tmp_path):
    """A second mission in the same --run-dir starts afresh (the first one's checkpoints name
    another run: left in place, the sim and the placer each waited for the other)."""
    results = []
    for _ in range(2):
        proc = run_lightplace(["graph", "--steps", "2", "--json", "--run-dir", str(tmp_path)],
                              timeout=240)
        assert proc.returncode == 0, proc.stderr
        results.append(json.loads(proc.stdout))
    assert results[0]["path"] == results[1]["path"]
    assert results[0]["rmse_per_step"] == results[1]["rmse_per_step"]


@pytest.mark.graph
def test_graph_json_stays_valid_with_verbose_node_output():
    proc = run_lightplace(["graph", "--steps", "1", "--json", "-v", "--keep-run-dir"], timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["settings"]["steps"] == 1
    assert "[sim]" in proc.stderr, "-v echoes the nodes' output on stderr"
    run_dir = Path(re.search(r"run folder (\S+)", proc.stderr).group(1))
    assert (run_dir / "result.json").is_file(), "--keep-run-dir keeps the folder"
    shutil.rmtree(run_dir)
