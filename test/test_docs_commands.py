"""Docs that cannot drift from the code (issue 35), without a ROS graph.

Every ``lightplace ...`` (also ``ros2 run lightplace_ros lightplace ...``) and
``ros2 launch lightplace_ros X.launch.py ...`` command shown in README.md, RESULTS.md and
docs/ (indented and fenced code blocks, inline code) is checked against the real parsers: the
subcommand exists, every flag is one of its flags (the parser ``lightplace_ros.cli`` builds),
every value of a flag or positional with choices is a valid choice and every other value
converts with the flag's own type, and every ``name:=value`` is an argument the launch file
declares (read with ``ast``: the launch packages are not installed on the pip path).

Placeholders: a value written ``<...>``, in capitals (``N``, ``DIR``, ``HOST:PORT``, ``FILE``),
or ``...`` is not checked (only that its flag exists); ``A|B|C`` is each alternative; a
synopsis's ``[...]`` brackets are dropped; ``<same flags>`` or ``...`` ends the checked part.
A usage line of the generated reference (``[-h]``) is a synopsis of the parser itself and is
skipped.

The glossary check: every term docs/glossary.md defines, used in a page before that page links
the glossary (or, in the glossary, before its definition), is reported; so is a synonym the
glossary retired.
"""
from __future__ import annotations

import argparse
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from lightplace_ros.docs_gen.launch_arguments import declared_arguments

ROOT = Path(__file__).resolve().parent.parent
GLOSSARY = ROOT / "docs" / "glossary.md"


def pages(root: Path = ROOT) -> list[Path]:
    return [root / "README.md", root / "RESULTS.md",
            *sorted((root / "docs").rglob("*.md"))]


@dataclass(frozen=True)
class Shown:
    """A command as a page shows it."""
    page: str
    line: int
    text: str


_INLINE = re.compile(r"`([^`\n]+)`")
_START = re.compile(r"(?:^|[\s(=])((?:\S*/)?lightplace(?=\s)|ros2 run lightplace_ros lightplace(?=\s)"
                    r"|ros2 launch lightplace_ros(?=\s))")


def _code_lines(text: str):
    """(line number, code) of every line in a code block, continuation lines joined."""
    lines = text.splitlines()
    fenced = False
    pending, start = "", 0
    # an indented block starts after a blank line (Markdown: it cannot interrupt a paragraph,
    # so a list item's indented continuation line is prose)
    in_block, after_blank = False, True
    for number, line in enumerate(lines, 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        indented = line.startswith("    ")
        if indented and (in_block or (after_blank and not line.lstrip().startswith(
                ("-", "|", "*")))):     # not a nested list item or table; within a block any
            in_block = True              # line (``    --enclave ...`` continuing a command)
        elif line.strip():
            in_block = False
        after_blank = not line.strip()
        if fenced or in_block:
            code = line.strip()
            if pending:
                code, number = pending + " " + code, start
            if code.endswith("\\"):
                pending, start = code[:-1].rstrip(), number
                continue
            pending = ""
            yield number, code


def shown_commands(path: Path, root: Path = ROOT) -> list[Shown]:
    """Every lightplace / ros2 launch command ``path`` shows, in code blocks and inline code."""
    text = path.read_text(encoding="utf-8")
    name = str(path.relative_to(root))
    found: list[Shown] = []
    candidates = list(_code_lines(text))
    for number, line in enumerate(text.splitlines(), 1):
        candidates += [(number, span) for span in _INLINE.findall(line)]
    for number, code in candidates:
        if "[-h]" in code:          # a generated usage line: the parser's own synopsis
            continue
        code = code.split(" #")[0] if not code.startswith("#") else ""
        for match in _START.finditer(code):
            found.append(Shown(name, number, code[match.start(1):]))
    return sorted(set(found), key=lambda s: (s.page, s.line, s.text))


_SHELL_END = {"|", "||", "&&", ";", ">", ">>", "2>", "2>&1", "&"}
_PLACEHOLDER = re.compile(r"^(<.*>|\.\.\.|[A-Z][A-Z0-9_.:/\-]*(\.\.\.)?|\$\(.*|\$[A-Z_]+|\{.*\})$")


def _words(text: str) -> list[str]:
    text = text.replace("\\|", "|")
    # "<run folder>" is one placeholder
    text = re.sub(r"<[^<>]*>", lambda m: m.group(0).replace(" ", "_"), text)
    try:
        words = shlex.split(text)
    except ValueError:
        words = text.split()
    out = []
    for word in words:
        if word in _SHELL_END or word.startswith(("2>", ">")):
            break
        if word.startswith("(") and out:     # a command in a sentence: "... (then ...)"
            break
        if word.endswith((";", ",")) and out:     # "... live.mcap; with a full ROS install"
            out.append(word[:-1])
            break
        out.append(word)
    return out


def is_placeholder(word: str) -> bool:
    return bool(_PLACEHOLDER.match(word.strip("[]"))) or word.strip("[]") in ("", "...")


def _alternatives(value: str) -> list[str]:
    return [v for v in value.strip("[]").split("|") if v]


def _value_problem(action: argparse.Action, value: str) -> str | None:
    """Why ``value`` cannot be the value of ``action``, or None."""
    for alternative in _alternatives(value):
        if is_placeholder(alternative):
            continue
        if action.choices is not None:
            if alternative not in action.choices:
                return f"{alternative!r} is not one of {sorted(map(str, action.choices))}"
            continue
        if callable(action.type) and action.type is not str:
            try:
                action.type(alternative)
            except (argparse.ArgumentTypeError, TypeError, ValueError) as exc:
                return f"{alternative!r}: {exc}"
    return None


def check_lightplace(words: list[str]) -> list[str]:
    """What is wrong with ``lightplace <words>`` against the real parsers ([] when nothing)."""
    from lightplace_ros.cli import SUBCOMMANDS, subcommand_parser
    words = [w for w in words if w not in ("[", "]")]
    while words and words[0].startswith("-"):      # common flags before the subcommand
        if words[0] not in ("-v", "-q", "--verbose", "--quiet", "--debug", "--version", "-h",
                            "--help"):
            return [f"{words[0]!r} is not a flag of lightplace itself"]
        words = words[1:]
    if not words or is_placeholder(words[0]) or words[0] in ("COMMAND", "<command>"):
        return []
    if words[0].endswith(":"):          # ``lightplace <command>: ...``: an error line shown
        return []
    if "|" in words[0]:                 # ``lightplace field|rehearse --foxglove``: each
        return [p for name in _alternatives(words[0]) for p in check_lightplace([name, *words[1:]])]
    if words[0] not in SUBCOMMANDS:
        return [f"no subcommand {words[0]!r}"]
    _, parser = subcommand_parser(words[0])
    options = parser._option_string_actions
    positionals = [a for a in parser._actions if not a.option_strings]
    problems: list[str] = []
    rest = words[1:]
    index, position = 0, 0
    while index < len(rest):
        word = rest[index].strip("[]")
        index += 1
        if word in ("<same_flags>", "<field_flags>", "...") or word.startswith("<same"):
            break
        if word == "--ros-args":
            break
        if word.startswith("-") and not re.fullmatch(r"-[0-9.]+", word):
            flag, _, inline = word.partition("=")
            if flag not in options:
                problems.append(f"{words[0]}: no flag {flag}")
                continue
            action = options[flag]
            if action.nargs == 0:
                continue
            if inline:
                value = inline
            elif index < len(rest) and (action.nargs != "?" or not rest[index].startswith("-")):
                value = rest[index]
                index += 1
            else:
                continue
            if action.nargs in ("+", "*", argparse.REMAINDER) or isinstance(action.nargs, int):
                values = [value]
                while action.nargs != 1 and index < len(rest) and not rest[index].startswith("-"):
                    values.append(rest[index])
                    index += 1
            else:
                values = [value]
            for value in values:
                problem = _value_problem(action, value)
                if problem:
                    problems.append(f"{words[0]} {flag}: {problem}")
            continue
        if position < len(positionals):
            action = positionals[position]
            if action.nargs == argparse.REMAINDER:
                break
            problem = _value_problem(action, word)
            if problem:
                problems.append(f"{words[0]} {action.dest}: {problem}")
            if action.nargs not in ("+", "*"):
                position += 1
        elif not is_placeholder(word):
            problems.append(f"{words[0]}: unexpected word {word!r}")
    return problems


def check_launch(words: list[str], root: Path = ROOT) -> list[str]:
    """What is wrong with ``ros2 launch lightplace_ros <words>``."""
    if not words or is_placeholder(words[0]):
        return []
    launch_file = root / "launch" / words[0]
    if not launch_file.is_file():
        return [f"no launch file launch/{words[0]}"]
    declared = declared_arguments(launch_file)
    problems = []
    for word in words[1:]:
        word = word.strip("[]")
        if word in ("--show-args", "-s", "--debug", "...") or is_placeholder(word):
            continue
        name, sep, _ = word.partition(":=")
        if not sep:
            problems.append(f"{words[0]}: {word!r} is not name:=value")
        elif name not in declared:
            problems.append(f"{words[0]}: no launch argument {name!r} (declared: "
                            f"{', '.join(sorted(declared))})")
    return problems


def check_shown(shown: Shown, root: Path = ROOT) -> list[str]:
    words = _words(shown.text)
    if words[:3] == ["ros2", "launch", "lightplace_ros"]:
        problems = check_launch(words[3:], root)
    else:
        if words[:3] == ["ros2", "run", "lightplace_ros"]:
            words = words[3:]
        problems = check_lightplace(words[1:])
    return [f"{shown.page}:{shown.line}: `{shown.text}`: {p}" for p in problems]


def all_problems(root: Path = ROOT) -> list[str]:
    return [problem for page in pages(root) for shown in shown_commands(page, root)
            for problem in check_shown(shown, root)]


def test_the_docs_show_many_commands():
    shown = [s for page in pages() for s in shown_commands(page)]
    assert len(shown) > 150
    kinds = {s.text.split()[0] if not s.text.startswith("ros2") else " ".join(s.text.split()[:2])
             for s in shown}
    assert "ros2 launch" in kinds


def test_every_command_in_the_docs_parses():
    problems = all_problems()
    assert not problems, "\n".join(problems)


def _copy_docs(tmp_path: Path) -> Path:
    import shutil
    for page in pages():
        target = tmp_path / page.relative_to(ROOT)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(page, target)
    shutil.copytree(ROOT / "launch", tmp_path / "launch")
    return tmp_path


@pytest.mark.parametrize("planted, reported", [
    ("    lightplace field --no-such-flag\n", "no flag --no-such-flag"),
    ("`lightplace rehearse --operator nobody`\n", "'nobody' is not one of"),
    ("`lightplace feild --steps 2`\n", "no subcommand 'feild'"),
    ("`lightplace graph --steps two`\n", "'two'"),
    ("    ros2 launch lightplace_ros field.launch.py rehersal:=true\n",
     "no launch argument 'rehersal'"),
    ("    ros2 launch lightplace_ros nowhere.launch.py\n", "no launch file"),
])
def test_a_planted_mistake_in_a_page_is_reported(tmp_path, planted, reported):
    root = _copy_docs(tmp_path)
    page = root / "docs" / "field-day.md"
    page.write_text(page.read_text(encoding="utf-8") + "\n" + planted, encoding="utf-8")
    problems = all_problems(root)
    assert len(problems) == 1 and reported in problems[0], problems
    assert problems[0].startswith("docs/field-day.md:")


def test_placeholders_and_synopses_pass():
    assert check_lightplace(["field", "--resume", "<run_folder>"]) == []
    assert check_lightplace(["mission", "[--level", "A|B|C|FILE]", "[--seed", "N]"]) == []
    assert check_lightplace(["experiment", "model|trigger|system|all", "--out", "DIR"]) == []
    assert check_lightplace(["experiment", "model|nothing"]) != []
    assert check_lightplace(["graph", "<same_flags>", "--bogus"]) == []


# ---- the glossary ---------------------------------------------------------------------------

#: a term's first line in docs/glossary.md: ``- **term**`` (its other spellings after ``/``)
_TERM = re.compile(r"^- \*\*(?P<terms>[^*]+)\*\*", re.M)
#: words the glossary retired in favour of one word per meaning
RETIRED = {r"\bre-?placements?\b": "re-configuration",
           # 'walk' as the count of re-configurations (five walks, a walk for the operator), not
           # a person walking somewhere
           r"\b(?:\d+|one|two|three|four|five|several|many|a)\s+walks?\b(?!\s+(?:to|the|through|"
           r"over|out|across)\b)": "re-configuration"}


def glossary_terms(glossary: Path = GLOSSARY) -> dict[str, re.Pattern]:
    """term -> the pattern of its uses in a page."""
    terms = {}
    for match in _TERM.finditer(glossary.read_text(encoding="utf-8")):
        spellings = [t.strip() for t in match.group("terms").split(" / ")]
        terms[spellings[0]] = re.compile("|".join(
            r"(?<![\w`/-])" + re.escape(s).replace(r"\ ", r"\s+") + r"(?![\w-])"
            for s in spellings))
    return terms


def _prose(text: str) -> str:
    """The page without code blocks, inline code, link targets and headings' anchors, with
    each removed character kept as a space (positions stay comparable)."""
    blank = lambda m: re.sub(r"[^\n]", " ", m.group(0))     # noqa: E731
    text = re.sub(r"```.*?```", blank, text, flags=re.S)
    text = re.sub(r"^    .*$", blank, text, flags=re.M)
    text = re.sub(r"`[^`\n]*`", blank, text)
    text = re.sub(r"\]\([^)]*\)", blank, text)
    text = re.sub(r"^#.*$", blank, text, flags=re.M)        # headings: a page's title
    return text


def glossary_problems(root: Path = ROOT) -> list[str]:
    glossary = root / "docs" / "glossary.md"
    terms = glossary_terms(glossary)
    problems = []
    for page in pages(root):
        # generated pages (the code's help, descriptors and result tables): their words are
        # the code's, so only the retired words are looked for there
        generated = bool({"reference", "results"} & set(page.parts))
        name = str(page.relative_to(root))
        raw = page.read_text(encoding="utf-8")
        text = _prose(raw)
        link = re.search(r"\]\((?:\.\./)?(?:docs/)?glossary\.md[)#]", raw)
        for term, pattern in terms.items():
            if page == glossary or generated:  # the glossary defines them all (a definition
                continue                       # may name a later one)
            limit = link.start() if link else len(raw)
            use = pattern.search(text)
            if use and use.start() < limit:
                line = text.count("\n", 0, use.start()) + 1
                problems.append(f"{name}:{line}: {term!r} used before the page links "
                                f"docs/glossary.md")
        for pattern, word in RETIRED.items():
            for use in re.finditer(pattern, text, re.I):
                line = text.count("\n", 0, use.start()) + 1
                if "Retired synonyms" in raw.splitlines()[line - 1]:
                    continue                  # the glossary naming what it retired
                problems.append(f"{name}:{line}: {use.group(0)!r}: the glossary's word is {word!r}")
    return problems


def test_the_glossary_defines_the_terms_the_issue_named():
    terms = glossary_terms()
    for term in ("oracle", "L^u", "L^s", "level", "regime", "history topic", "Logprob",
                 "Every n", "re-configuration", "placement", "configuration"):
        assert term in terms, term


def test_every_glossary_term_is_linked_before_it_is_used():
    problems = glossary_problems()
    assert not problems, "\n".join(problems)


def test_a_term_used_before_the_glossary_link_is_reported(tmp_path):
    root = _copy_docs(tmp_path)
    page = root / "docs" / "bags.md"
    page.write_text("The oracle, first.\n\n" + page.read_text(encoding="utf-8"), encoding="utf-8")
    problems = [p for p in glossary_problems(root) if p.startswith("docs/bags.md")]
    assert problems == ["docs/bags.md:1: 'oracle' used before the page links docs/glossary.md"]


def test_a_retired_word_in_a_generated_page_is_reported(tmp_path):
    """The generated pages carry the code's own words (help, descriptors, result tables), so a
    retired word there is one the code still prints."""
    root = _copy_docs(tmp_path)
    page = root / "docs" / "reference" / "commands.md"
    page.write_text(page.read_text(encoding="utf-8") + "\nPrints the re-placement budget.\n",
                    encoding="utf-8")
    problems = [p for p in glossary_problems(root) if p.startswith("docs/reference/")]
    assert len(problems) == 1 and "'re-placement'" in problems[0], problems


def test_the_field_files_page_is_generated_from_the_files():
    """docs/reference/field-files.md shows params/field.yaml and params/levels/field.yaml as they
    are (regenerate with python -m lightplace_ros.docs_gen after changing either)."""
    from lightplace_ros.docs_gen import field_files
    assert field_files.OUTPUT.read_text(encoding="utf-8") == field_files.render(), \
        "docs/reference/field-files.md is stale: run python -m lightplace_ros.docs_gen"
    text = field_files.render()
    for key in ("grid_origin_x", "n_configured_lights", "line_format", "max_reconfigurations"):
        assert key in text, key


def test_the_launch_arguments_page_is_generated_from_the_launch_files():
    from lightplace_ros.docs_gen import launch_arguments
    assert launch_arguments.OUTPUT.read_text(encoding="utf-8") == launch_arguments.render(), \
        "docs/reference/launch-arguments.md is stale: run python -m lightplace_ros.docs_gen"
    field = declared_arguments(ROOT / "launch" / "field.launch.py")
    assert all(f"| `{name}` |" in launch_arguments.render() for name in field)
