"""Facts the hand-written docs quote from the code, checked against the code (issue 35's
"docs that cannot drift", for what the command check of test_docs_commands.py cannot see).

Pure and fast (no ROS graph, no node process): node parameters come from the generated
docs/reference/nodes.md (test_reference_docs.py keeps it equal to the nodes' own descriptors),
interfaces from the running graphs' snapshot docs/reference/graph_interfaces.json (kept by
test_graph_docs.py), CLI defaults from the ``lightplace`` parsers, pins from requirements/.

- Pins: every ``package==version`` a page shows is the pin of requirements/.
- Parameters: a value quoted beside a parameter's name (backoff_distance (0.05 m),
  odom_timeout, 1 s; buffer_size 15; light_cutoff: 10) is that parameter's default in the
  node or a value a shipped params or level file sets; a name quoted with a value, or set
  with ``name:=value``, is a node parameter, a params or level file key or a launch argument.
- Names: every source, params or docs file a page names by its path exists, every dotted
  module or attribute name resolves, every key API of core-interfaces.md is defined.
- Tables: concepts.md's systems (core.settings.SYSTEMS) and node table (the sim graph),
  bags.md's topics (both graphs).
- Quoted settings: the CLI defaults (QUOTED_DEFAULTS) and shipped field settings
  (QUOTED_FIELD_SETTINGS) the prose quotes are the parsers' and params/'s.
"""
from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import pytest
import yaml

from lightplace_ros.docs_gen.launch_arguments import declared_arguments

ROOT = Path(__file__).resolve().parent.parent


def hand_written_pages(root: Path = ROOT) -> list[Path]:
    """README, RESULTS and docs/ without the generated pages (their first line says so) and
    the generated results."""
    pages = [root / "README.md", root / "RESULTS.md", *sorted((root / "docs").rglob("*.md"))]
    return [p for p in pages if "results" not in p.relative_to(root).parts
            and not p.read_text(encoding="utf-8").startswith("<!-- generated")]


def _line(text: str, position: int) -> int:
    return text.count("\n", 0, position) + 1


def _same(quoted: str, actual) -> bool:
    """A quoted value equals a value of the code: numbers by value, text as text."""
    quoted = str(quoted).strip("'\"")
    try:
        return float(quoted) == float(actual)
    except (TypeError, ValueError):
        return quoted == str(actual).strip("'\"")


# ---- pins -----------------------------------------------------------------------------------

_PIN = re.compile(r"(?<![\w.-])([A-Za-z][A-Za-z0-9_.-]*)==([0-9][A-Za-z0-9.+!-]*)")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@lru_cache(maxsize=None)
def requirement_pins() -> dict[str, str]:
    pins = {}
    for path in sorted((ROOT / "requirements").glob("*.txt")):
        for line in path.read_text(encoding="utf-8").splitlines():
            match = _PIN.match(line.split("#")[0].strip())
            if match:
                pins[_norm(match.group(1))] = match.group(2)
    return pins


def pin_problems(text: str) -> list[tuple[int, str]]:
    """(line, what is wrong) for every pin in ``text`` that is not requirements/' pin."""
    pins, problems = requirement_pins(), []
    for match in _PIN.finditer(text):
        name, version = _norm(match.group(1)), match.group(2)
        if name not in pins:
            problems.append((_line(text, match.start()),
                             f"{match.group(0)}: not pinned in requirements/"))
        elif pins[name] != version:
            problems.append((_line(text, match.start()),
                             f"{match.group(0)}: requirements/ pins {pins[name]}"))
    return problems


def test_every_pin_a_page_shows_is_the_requirements_pin():
    problems = [f"{page.relative_to(ROOT)}:{line}: {what}" for page in hand_written_pages()
                for line, what in pin_problems(page.read_text(encoding="utf-8"))]
    assert not problems, "\n".join(problems)


def test_a_stale_or_unpinned_pin_is_reported():
    problems = pin_problems("    pip install numpy \\\n        gtsam==0.0.1 nothing-here==1.0\n")
    assert problems == [(2, f"gtsam==0.0.1: requirements/ pins {requirement_pins()['gtsam']}"),
                        (2, "nothing-here==1.0: not pinned in requirements/")]


# ---- parameters -----------------------------------------------------------------------------

_NODES_ROW = re.compile(r"^\| `([a-z][a-z0-9_]*)` \| [^|]+ \| `([^`]*)` \|", re.M)


def _yaml_leaves(data, out: dict[str, set]) -> None:
    """Every key of ``data`` (at any depth) -> the values it is given (a list of plain values
    is one value)."""
    if isinstance(data, list):
        for item in data:
            _yaml_leaves(item, out)
    elif isinstance(data, dict):
        for key, value in data.items():
            values = out.setdefault(str(key), set())
            if isinstance(value, dict) or (isinstance(value, list) and any(
                    isinstance(v, (dict, list)) for v in value)):
                _yaml_leaves(value, out)
            else:
                values.add(str(value))


@lru_cache(maxsize=None)
def known_values() -> dict[str, frozenset]:
    """name -> the values the code gives it: every node parameter with its default (nodes.md),
    every key of a shipped params or level file with the values set there."""
    values: dict[str, set] = {}
    nodes = (ROOT / "docs" / "reference" / "nodes.md").read_text(encoding="utf-8")
    for name, default in _NODES_ROW.findall(nodes):
        values.setdefault(name, set()).add(default.strip('"'))
    for path in sorted((ROOT / "params").rglob("*.yaml")):
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError:
            continue
        _yaml_leaves(data, values)
    return {name: frozenset(v) for name, v in values.items()}


@lru_cache(maxsize=None)
def launch_arguments() -> frozenset:
    return frozenset(name for path in (ROOT / "launch").glob("*.launch.py")
                     for name in declared_arguments(path))


_NAME = r"`([a-z][a-z0-9]*(?:_[a-z0-9]+)+)`"
_NUMBER = r"(-?[0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)"
#: a value quoted beside a parameter's name
QUOTES = (re.compile(_NAME + r"\s*\(" + _NUMBER + r"(?=[\s,;)])"),     # `name` (0.05 m)
          re.compile(_NAME + r",\s+" + _NUMBER + r"\s*(?:s|m|V|ms|Hz)\b"),   # `name`, 1 s
          re.compile(_NAME + r"\s+" + _NUMBER + r"(?=[\s,;)])"),     # `name` 15
          re.compile(r"`([a-z][a-z0-9_]*): " + _NUMBER + r"`"))        # `name: 10`
#: a name given a value: ``name:=value`` (-p, ros2 launch)
SETS = re.compile(r"(?<![\w/-])([a-z][a-z0-9_]*):=")


def parameter_problems(page: Path, root: Path = ROOT) -> list[str]:
    text = page.read_text(encoding="utf-8")
    known, problems = known_values(), []
    where = lambda m: f"{page.relative_to(root)}:{_line(text, m.start())}"  # noqa: E731
    for pattern in QUOTES:
        for match in pattern.finditer(text):
            name, value = match.group(1), match.group(2)
            if text[max(0, match.start() - 5):match.start()] == "with ":
                continue        # "with `dense_limit: 0` there": a setting tried, not the code's
            if name not in known:
                problems.append(f"{where(match)}: `{name}` ({value}): no node parameter or "
                                f"params/level file key of that name")
            elif not any(_same(value, v) for v in known[name]):
                problems.append(f"{where(match)}: `{name}` quoted as {value}, the code has "
                                f"{', '.join(sorted(known[name]))}")
    for match in SETS.finditer(text):
        name = match.group(1)
        if name not in known and name not in launch_arguments() and name != "name":
            problems.append(f"{where(match)}: {name}:= sets no node parameter or launch argument")
    return problems


def test_every_parameter_value_a_page_quotes_is_the_codes():
    problems = [p for page in hand_written_pages() for p in parameter_problems(page)]
    assert not problems, "\n".join(problems)


def test_the_pages_quote_parameters():
    """The check sees the quotes it is for (a pattern that matched nothing would pass)."""
    text = (ROOT / "docs" / "field-day.md").read_text(encoding="utf-8")
    seen = {m.group(1) for pattern in QUOTES for m in pattern.finditer(text)}
    assert {"backoff_distance", "battery_warn_v", "odom_timeout", "pose_wait",
            "buffer_size"} <= seen, seen


@pytest.mark.parametrize("planted, reported", [
    ("A bump backs off `backoff_distance` (0.5 m).\n", "quoted as 0.5"),
    ("No pose for `odom_timeout`, 3 s stops it.\n", "quoted as 3"),
    ("The sensor waits `silence_timeot` (2 s).\n", "no node parameter"),
    ("    lightplace operator -p respons_timeout:=300.0\n", "respons_timeout:= sets no"),
])
def test_a_planted_wrong_parameter_is_reported(tmp_path, planted, reported):
    page = tmp_path / "docs" / "page.md"
    page.parent.mkdir()
    page.write_text("# A page\n\n" + planted, encoding="utf-8")
    problems = parameter_problems(page, tmp_path)
    assert len(problems) == 1 and reported in problems[0], problems
    assert problems[0].startswith("docs/page.md:3:")


# ---- files ----------------------------------------------------------------------------------

#: a path with a folder, of a source, params, build or docs file, as a page writes it in code
_PATH = re.compile(r"`((?:[\w.*-]+/)+[\w.*-]+\.(?:py|yaml|yml|md|xml|json|txt|sh|bash|svg|png|"
                   r"rviz|mcap|cmake|csv|msg|action))`")
#: where a page's path may be relative to: the repository, the package, its core, the
#: interface package (and the page's own folder)
_BASES = (ROOT, ROOT / "lightplace_ros", ROOT / "lightplace_ros" / "core", ROOT / "msg_defs")
#: paths of files outside the repository: the config folder's, the Kobuki driver's
ELSEWHERE = {"levels/field.yaml", "levels/field-no-unknown.yaml", "config/kobuki_node_params.yaml"}


def path_problems(page: Path, root: Path = ROOT) -> list[str]:
    text = page.read_text(encoding="utf-8")
    problems = []
    for match in _PATH.finditer(text):
        path = match.group(1)
        if path in ELSEWHERE or path.split("/")[0].isupper():     # DIR/runs.csv: a placeholder
            continue
        if not any(list(base.glob(path)) for base in (*_BASES, page.parent)):
            problems.append(f"{page.relative_to(root)}:{_line(text, match.start())}: `{path}`: "
                            f"no such file in the repository")
    return problems


def test_every_file_a_page_names_exists():
    problems = [p for page in hand_written_pages() for p in path_problems(page)]
    assert not problems, "\n".join(problems)


def test_a_file_that_moved_is_reported(tmp_path):
    page = tmp_path / "docs" / "page.md"
    page.parent.mkdir()
    page.write_text("The bridge (`core/field/go_to_cel.py`, `core/field/go_to_cell.py`).\n",
                    encoding="utf-8")
    assert path_problems(page, tmp_path) == [
        "docs/page.md:1: `core/field/go_to_cel.py`: no such file in the repository"]


#: a dotted name in code: ``core.mission.run_mission``, ``graph.cpu_layout`` (a module of the
#: package, or of its core, then attributes or submodules)
_DOTTED = re.compile(r"`([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)(?:\(\))?`")
_PACKAGES = ("lightplace_ros", "lightplace_ros.core", "lightplace_ros.core.light",
             "lightplace_ros.core.belief", "lightplace_ros.core.decision",
             "lightplace_ros.core.field", "lightplace_ros.nodes", "lightplace_ros.cli")
#: the last part of a file name, not an attribute
_EXTENSIONS = {"json", "yaml", "yml", "py", "md", "png", "mcap", "csv", "svg", "xml", "txt",
               "sh", "bash", "rviz", "toml", "cfg", "a", "b", "k"}


def _resolves(module: str, attributes: list[str]) -> bool:
    import importlib
    obj = importlib.import_module(module)
    for name in attributes:
        if hasattr(obj, name):
            obj = getattr(obj, name)
            continue
        try:
            obj = importlib.import_module(f"{obj.__name__}.{name}")
        except (ImportError, AttributeError):
            return False
    return True


def dotted_name_problem(dotted: str) -> str | None:
    """Why ``dotted`` names nothing in the package, or None (also for a name that is not the
    package's: ``Navigator.propose``, ``field_result.json``)."""
    import importlib.util
    parts = dotted.split(".")
    if parts[-1] in _EXTENSIONS:
        return None
    if parts[0] == "lightplace_ros":
        candidates = ["lightplace_ros"]
    else:
        candidates = [f"{package}.{parts[0]}" for package in _PACKAGES
                      if importlib.util.find_spec(f"{package}.{parts[0]}") is not None]
        if not candidates:
            return None
    if any(_resolves(module, parts[1:]) for module in candidates):
        return None
    return f"`{dotted}`: no such module or attribute in lightplace_ros"


def test_every_dotted_name_a_page_gives_exists():
    problems = []
    for page in hand_written_pages():
        text = page.read_text(encoding="utf-8")
        for match in _DOTTED.finditer(text):
            problem = dotted_name_problem(match.group(1))
            if problem:
                problems.append(f"{page.relative_to(ROOT)}:{_line(text, match.start())}: {problem}")
    assert not problems, "\n".join(problems)


def test_a_dotted_name_that_moved_is_reported():
    assert dotted_name_problem("core.event_order.EventSequencer") is not None
    assert dotted_name_problem("core.belief.event_order.EventSequencer") is None
    assert dotted_name_problem("Navigator.propose") is None      # not a module path


# ---- CLI defaults ---------------------------------------------------------------------------

#: (page, pattern whose groups are quoted defaults, the (subcommand, flag) of each group)
QUOTED_DEFAULTS = (
    ("README.md", r"\(level (\w), env (\d+), seed (\d+), (\d+) steps\)",
     [("mission", "--level"), ("mission", "--env-seed"), ("mission", "--seed"),
      ("mission", "--steps")]),
    ("docs/getting-started.md", r"running level (\w), env (\d+), seed (\d+), (\d+) steps",
     [("graph", "--level"), ("graph", "--env-seed"), ("graph", "--seed"), ("graph", "--steps")]),
    ("docs/reference/behaviour.md", r"`--env-seed` \(the world:[^;]*; default (\d+)\)",
     [("mission", "--env-seed")]),
    ("docs/reference/behaviour.md", r"`--seed` \(the run:[^;]*; default (\d+)\)",
     [("mission", "--seed")]),
    ("docs/field-day.md", r"`lightplace operator --web \[--bind HOST\] \[--port N\]`, default "
                          r"([0-9.]+):(\d+)", [("operator", "--bind"), ("operator", "--port")]),
    ("docs/field-day.md", r"`field_<date>_<time>` under `([^`]+)`, `--runs-dir` to change",
     [("field", "--runs-dir")]),
    ("docs/field-day.md", r"Without `--time-scale` the stand-ins run in real time \((\d+)\)",
     [("rehearse", "--time-scale")]),
    ("docs/experiments.md", r"experiment all --out results\s+# (\d+) envs x (\d+) seeds",
     [("experiment", "--envs"), ("experiment", "--seeds")]),
    ("docs/experiments.md", r"field-study --out field_study\s+# (\d+) seeds, (\d+) steps, every "
                            r"cell, time scale (\d+)",
     [("field-study", "--seeds"), ("field-study", "--steps"), ("field-study", "--time-scale")]),
    ("docs/experiments.md", r"`--survey-budget N`[^;]*; (\d+) \(the default\)",
     [("field-study", "--survey-budget")]),
)


def cli_default(subcommand: str, flag: str):
    """The parser's default of ``flag``, or where that is None the default its help names
    (``(default 8642; ...)``, ``(default: 5; quick 1)``)."""
    from lightplace_ros.cli import subcommand_parser
    _, parser = subcommand_parser(subcommand)
    action = parser._option_string_actions[flag]
    if action.default is not None:
        return action.default
    match = re.search(r"\(default:? ([^;),\s]+)", action.help or "")
    assert match, f"lightplace {subcommand} {flag}: no default, none named in its help"
    return match.group(1)


def quoted_default_problems(text: str, pattern: str, flags) -> list[str]:
    """What ``text`` quotes wrong of the defaults ``pattern``'s groups quote (``flags``)."""
    match = re.search(pattern, text)
    if not match:
        return [f"no longer quotes these defaults ({flags}): update the row of "
                f"QUOTED_DEFAULTS, or drop it with the quote"]
    problems = []
    for (subcommand, flag), quoted in zip(flags, match.groups()):
        actual = cli_default(subcommand, flag)
        if not _same(quoted, actual):
            problems.append(f"line {_line(text, match.start())}: quotes {quoted} for lightplace "
                            f"{subcommand} {flag}, its default is {actual}")
    return problems


@pytest.mark.parametrize("page, pattern, flags", QUOTED_DEFAULTS,
                         ids=[f"{p}:{f[0][0]} {f[0][1]}" for p, _, f in QUOTED_DEFAULTS])
def test_a_default_a_page_quotes_is_the_parsers(page, pattern, flags):
    problems = quoted_default_problems((ROOT / page).read_text(encoding="utf-8"), pattern, flags)
    assert not problems, f"{page}: " + "\n".join(problems)


def test_a_wrong_quoted_default_is_reported():
    page, pattern, flags = QUOTED_DEFAULTS[0]
    text = (ROOT / page).read_text(encoding="utf-8").replace("seed 0, 100 steps",
                                                             "seed 0, 70 steps")
    problems = quoted_default_problems(text, pattern, flags)
    assert len(problems) == 1 and "quotes 70 for lightplace mission --steps, its default is 100" \
        in problems[0], problems


# ---- the systems ----------------------------------------------------------------------------

#: the words of docs/concepts.md's systems table for the settings' values
_SYSTEM_WORDS = {"factor graph": "factor-graph", "residual GP": "gp", "Logprob": "logprob",
                 "Every n": "every", "Nelder-Mead": "nelder-mead", "improved": "improved"}


def test_the_systems_table_is_core_settings_systems():
    """docs/concepts.md "The systems" (the page every command's --system help points to) shows
    core.settings.SYSTEMS row for row, and names the default of mission and graph."""
    from lightplace_ros.core.settings import DEFAULT_SYSTEM, SYSTEMS
    text = (ROOT / "docs" / "concepts.md").read_text(encoding="utf-8")
    section = text.split("## The systems", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z-]+)` \| ([^|]+) \| ([^|]+) \| [a-z]+ =? ?([0-9.]+) \| "
                      r"([^|]+) \| ([^|]+) \|$", section, re.M)
    shown = {name: (_SYSTEM_WORDS[belief.strip()], _SYSTEM_WORDS[trigger.strip()], float(param),
                    _SYSTEM_WORDS[placer.strip()]) for name, belief, trigger, param, placer, _
             in rows}
    assert shown == {name: (m, t, float(p), pl) for name, (m, t, p, pl) in SYSTEMS.items()}
    default_rows = [name for name, *_, what in rows if "the default of `mission`" in what]
    assert default_rows == [DEFAULT_SYSTEM]


# ---- the core's interfaces ------------------------------------------------------------------

def core_interface_problems(text: str) -> list[str]:
    """Every name docs/core-interfaces.md's table gives as a module's key API (``make_planner``,
    ``Planner.plan``, ``LightConfiguration.validate``) is defined in that module (or in a
    module beside it: ``ScenarioError`` of the level files is scenario.py's)."""
    import importlib
    import pkgutil
    problems = []
    for line in text.splitlines():
        if not re.match(r"^\| `[\w/]+\.py`", line):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        names = [n.replace("/", ".") for n in re.findall(r"`([\w/]+)\.py`", cells[0])]
        modules = [importlib.import_module(f"lightplace_ros.core.{n}") for n in names]
        package = importlib.import_module(modules[0].__name__.rpartition(".")[0])
        beside = [importlib.import_module(f"{package.__name__}.{m.name}")
                  for m in pkgutil.iter_modules(package.__path__)]
        for api in re.findall(r"`([^`]+)`", cells[-1]):
            match = re.match(r"([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)", api)
            if not match:
                continue                 # `.unit_maps(...)`: a method of the one before
            path = match.group(1).split(".")

            def defines(module) -> bool:
                obj = module
                for part in path:
                    if not hasattr(obj, part):
                        return False
                    obj = getattr(obj, part)
                return True
            if not any(defines(m) for m in modules) and not any(defines(m) for m in beside):
                problems.append(f"{cells[0]}: `{api}`: {match.group(1)} is not defined there")
    return problems


def test_every_key_api_of_the_core_interfaces_page_exists():
    text = (ROOT / "docs" / "core-interfaces.md").read_text(encoding="utf-8")
    assert text.count("\n| `") > 15         # the table is there
    problems = core_interface_problems(text)
    assert not problems, "\n".join(problems)


def test_a_renamed_core_function_is_reported():
    row = ("| `decision/planner.py` | POMCPOW | `plan_route(cell, snapshot, rng)`, "
           "`make_planner(name)` |")
    assert core_interface_problems(row) == [
        "`decision/planner.py`: `plan_route(cell, snapshot, rng)`: plan_route is not defined there"]


# ---- the topics bags.md describes -----------------------------------------------------------

def _snapshot() -> dict:
    import json
    return json.loads((ROOT / "docs" / "reference" / "graph_interfaces.json").read_text(
        encoding="utf-8"))


def topic_table_problems(text: str, snapshot: dict) -> list[str]:
    """bags.md's "What each topic carries" against the running graphs' snapshot: every topic
    of a row is published in the graph the row names by the node it names, with one of the
    row's types; every topic a lightplace node publishes (the rehearsal's stand-ins of the
    Kobuki driver and the sensor aside) has a row."""
    publishers: dict[tuple[str, str], dict[str, str]] = {}    # (graph, topic) -> node -> type
    for graph in ("sim", "field"):
        for node, interfaces in snapshot[graph].items():
            for topic, types in interfaces["publishers"].items():
                publishers.setdefault((graph, topic), {})[node] = types[0]
    section = text.split("## What each topic carries", 1)[1].split("\n## ", 1)[0]
    problems, shown = [], set()
    for row in re.findall(r"^\| (`.*)$", section, re.M):
        topics_cell, types_cell, _, by = [c.strip() for c in row.rstrip("|").split(" | ")]
        if types_cell == "actions":
            continue
        topics = ["/" + t.lstrip("/") for t in re.findall(r"`([^`]+)`", topics_cell)]
        shown.update(topics)
        if by == "every mission node":
            continue
        # "`sim` (field: `turtlebot_bridge`)", "`planner`, `placer`" (one per topic),
        # "`sim` (field: `desired_map` from `field_survey`)" (the field note on one topic only),
        # "field: `field_survey`" (the field graph only)
        sim_part, _, field_part = by.partition("field:")
        sim_nodes = re.findall(r"`([^`]+)`", sim_part)
        field_names = re.findall(r"`([^`]+)`", field_part)
        noted = ["/" + n for n in field_names if "/" + n in topics]
        field_nodes = [n for n in field_names if "/" + n not in topics]
        pick = lambda nodes, i: nodes[i] if len(nodes) == len(topics) else nodes[0]  # noqa: E731
        for i, topic in enumerate(topics):
            expected = {"sim": pick(sim_nodes, i)} if sim_nodes else {}
            if not field_part:
                expected["field"] = pick(sim_nodes, i)      # the same node in both graphs
            elif not noted or topic in noted:
                expected["field"] = pick(field_nodes, i)
            for graph, node in expected.items():
                published = publishers.get((graph, topic), {})
                if node not in published:
                    problems.append(f"{topic}: not published by {node} in the {graph} graph "
                                    f"(publishers: {sorted(published) or 'none'})")
                elif published[node].rsplit("/", 1)[-1] not in {
                        t.strip().split(" ")[0].rsplit("/", 1)[-1]
                        for t in types_cell.split(",")}:
                    problems.append(f"{topic}: type {published[node]}, the row says {types_cell}")
    stand_ins = set(snapshot.get("rehearsal_only", {}))
    ours = {topic for (graph, topic), nodes in publishers.items() if set(nodes) - stand_ins}
    problems += [f"{topic}: published, but bags.md has no row for it" for topic in
                 sorted(ours - shown)]
    return problems


def test_the_topic_table_of_bags_md_is_the_running_graphs():
    text = (ROOT / "docs" / "bags.md").read_text(encoding="utf-8")
    problems = topic_table_problems(text, _snapshot())
    assert not problems, "\n".join(problems)


def test_a_wrong_publisher_or_a_missing_row_is_reported():
    text = (ROOT / "docs" / "bags.md").read_text(encoding="utf-8")
    text = text.replace("| `lights` | MarkerArray (latched) | the placed lights | `placer` |",
                        "| `lights` | MarkerArray (latched) | the placed lights | `belief` |")
    text = re.sub(r"^\| `survey/route` .*\n", "", text, flags=re.M)
    assert sorted(topic_table_problems(text, _snapshot())) == [
        "/lights: not published by belief in the field graph (publishers: ['placer'])",
        "/lights: not published by belief in the sim graph (publishers: ['placer'])",
        "/survey/route: published, but bags.md has no row for it"]


def test_the_node_table_of_concepts_md_is_the_running_sim_graph():
    """docs/concepts.md "The node graph": every topic or action a node's row names under "in"
    is one it subscribes to or serves, under "out" one it publishes or sends goals to."""
    snapshot = _snapshot()["sim"]
    text = (ROOT / "docs" / "concepts.md").read_text(encoding="utf-8")
    section = text.split("## The node graph", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z_]+)`[^|]*\| (.*) \| (.*) \|$", section, re.M)
    assert {node for node, _, _ in rows} == set(snapshot)
    problems = []
    for node, inputs, outputs in rows:
        interfaces = snapshot[node]
        for column, kinds, where in ((inputs, ("subscriptions", "action_servers"), "in"),
                                     (outputs, ("publishers", "action_clients"), "out")):
            have = {name for kind in kinds for name in interfaces[kind]}
            problems += [f"{node} {where}: `{name}` is not one of its {' or '.join(kinds)}"
                         for name in re.findall(r"`([^`]+)`", column)
                         if "/" + name.lstrip("/") not in have]
    assert not problems, "\n".join(problems)


#: (page, pattern whose groups quote the shipped field files, the (file, key) of each group)
QUOTED_FIELD_SETTINGS = (
    ("docs/field-day.md", r"13x13 grid at (0\.\d+) m, (\d+) steps, planner depth\s+(\d+)",
     [("levels/field.yaml", "spacing"), ("field.yaml", "steps"), ("field.yaml", "planner_depth")]),
    ("docs/field-day.md", r"`params/field\.yaml` sets (\d+) and (\d+)",
     [("field.yaml", "max_reconfigurations"),
      ("field.yaml", "min_steps_between_reconfigurations")]),
    ("docs/concepts.md", r"`params/field\.yaml` sets ([0-9.]+), so placer",
     [("field.yaml", "fixed_brightness")]),
    ("docs/field-day.md", r"`n_configured_lights` of the room: (\d+) in `field`, (\d+) in "
                          r"`field-no-unknown`;\s+they are not dimmed, `fixed_brightness` "
                          r"([0-9.]+)\)",
     [("levels/field.yaml", "n_configured_lights"),
      ("levels/field-no-unknown.yaml", "n_configured_lights"), ("field.yaml", "fixed_brightness")]),
    ("docs/field-day.md", r"a floor of 13 x 13 cells of\s+(0\.\d+) m",
     [("levels/field.yaml", "spacing")]),
)


@pytest.mark.parametrize("page, pattern, keys", QUOTED_FIELD_SETTINGS,
                         ids=[f"{p}:{k[0][1]}" for p, _, k in QUOTED_FIELD_SETTINGS])
def test_a_field_setting_a_page_quotes_is_the_shipped_files(page, pattern, keys):
    text = (ROOT / page).read_text(encoding="utf-8")
    match = re.search(pattern, text)
    assert match, f"{page} no longer quotes {keys}: update the row of QUOTED_FIELD_SETTINGS"
    for (name, key), quoted in zip(keys, match.groups()):
        data = yaml.safe_load((ROOT / "params" / name).read_text(encoding="utf-8"))
        values = {}
        _yaml_leaves(data, values)
        assert any(_same(quoted, v) for v in values[key]), \
            f"{page}: quotes {key} {quoted}, params/{name} sets {sorted(values[key])}"


def test_the_json_keys_getting_started_lists_are_the_missions():
    """getting-started.md "Reading the JSON": its table names every top-level key of
    ``lightplace mission --json`` (MissionResult's fields, and the ``references`` and
    ``metrics`` the command adds) and nothing else, and every reference point."""
    from dataclasses import fields
    from lightplace_ros.core.evaluation import ReferencePoints
    from lightplace_ros.core.mission import MissionResult
    text = (ROOT / "docs" / "getting-started.md").read_text(encoding="utf-8")
    section = text.split("## Reading the JSON", 1)[1].split("\n## ", 1)[0]
    listed = {key for row in re.findall(r"^\| (`[^|]+) \|", section, re.M)
              for key in re.findall(r"`([a-z_]+)`", row)}
    assert listed == {f.name for f in fields(MissionResult)} | {"references", "metrics"}
    references = section.split("| `references` |", 1)[1].split("\n", 1)[0]
    words = {"all_off": "all lights off", "floor": "floor", "oracle": "oracle"}
    for name in (f.name for f in fields(ReferencePoints)):
        assert words.get(name, f"`{name}`") in references, name


def test_the_readme_lists_every_subcommand():
    """README.md's command table has a row for every ``lightplace`` subcommand (it lacked
    field-report), and no row for one that does not exist."""
    from lightplace_ros.cli import SUBCOMMANDS
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = {row.split()[0] for row in re.findall(r"^\| `lightplace ([a-z-]+(?: [a-z]+)?)` \|",
                                                 text, re.M)}
    assert rows == set(SUBCOMMANDS)
