"""``docs/reference/commands.md``: every ``lightplace`` subcommand, from its own parser.

Each subcommand's parser is built as ``lightplace`` builds it (``cli._parse_and_run``: the
module's ``add_arguments`` plus the common flags), and the page is written from the parser's
actions: the usage line, and for every flag its type (the allowed values a ``cli/checks.py``
type names in its error), choices, default and help. The behaviour contract is the module's
docstring (which is also its ``--help`` description). The text is built here, not by argparse's
help formatter, so it depends on neither the terminal's width nor the Python version.
"""
from __future__ import annotations

import argparse
import sys

from lightplace_ros.docs_gen.markdown import (REFERENCE, code, docstring_markdown,
                                              generated_line, page_main, table)

OUTPUT = REFERENCE / "commands.md"
COMMAND = "python -m lightplace_ros.docs_gen.commands"
#: the page with the rules every subcommand shares (exit codes, checks, output, run folders)
SHARED_RULES = "behaviour.md"


def command_parser(name: str):
    """``(module, parser)`` of subcommand ``name``, built as ``lightplace`` builds it."""
    from lightplace_ros.cli import subcommand_parser
    return subcommand_parser(name)


def _metavar(action: argparse.Action, choices: bool = True) -> str:
    if action.metavar is not None:
        return action.metavar if isinstance(action.metavar, str) else " ".join(action.metavar)
    if action.choices is not None and choices:
        return "{" + ",".join(map(str, action.choices)) + "}"
    return action.dest if not action.option_strings else action.dest.upper()


def _with_nargs(action: argparse.Action, metavar: str) -> str:
    if isinstance(action.nargs, int):
        return " ".join([metavar] * action.nargs)
    return {None: metavar, argparse.OPTIONAL: f"[{metavar}]",
            argparse.ZERO_OR_MORE: f"[{metavar} ...]",
            argparse.ONE_OR_MORE: f"{metavar} [{metavar} ...]", argparse.REMAINDER: "...",
            argparse.PARSER: f"{metavar} ..."}[action.nargs]


def _invocation(action: argparse.Action, first_only: bool = True) -> str:
    """How the flag is written: ``--steps STEPS``, ``--json``, ``-o OUTPUT, --output OUTPUT``
    (all its names unless ``first_only``, which also spells out the choices, as the usage
    line does)."""
    value = "" if action.nargs == 0 else _with_nargs(action, _metavar(action, first_only))
    if not action.option_strings:   # the table names what the usage line shows as "..."
        return f"{_metavar(action)} ..." if value == "..." and not first_only else value
    names = action.option_strings[:1] if first_only else action.option_strings
    return ", ".join(f"{name} {value}".strip() for name in names)


def usage(parser: argparse.ArgumentParser) -> str:
    """The usage line, on one line: optionals (a mutually exclusive group as ``[-v | -q]``),
    then positionals, as argparse orders them."""
    groups = {id(a): group for group in parser._mutually_exclusive_groups
              for a in group._group_actions}
    words, done = [parser.prog], set()
    actions = parser._actions
    for action in [a for a in actions if a.option_strings] + [a for a in actions if not a.option_strings]:
        if action.help is argparse.SUPPRESS or id(action) in done:
            continue
        group = groups.get(id(action))
        members = group._group_actions if group is not None else [action]
        done |= {id(a) for a in members}
        text = " | ".join(_invocation(a) for a in members)
        required = group.required if group is not None else action.required
        if not action.option_strings or (required and len(members) == 1):
            words.append(text)
        else:
            words.append(f"({text})" if required else f"[{text}]")
    return " ".join(words)


def _type_text(action: argparse.Action) -> str:
    """What the flag takes: a switch, a count, the choices, or the values its type allows."""
    if isinstance(action, argparse._CountAction):
        return "count (repeatable)"
    if action.nargs == 0:
        return "switch"
    if action.choices is not None:
        text = "one of " + ", ".join(code(c) for c in action.choices)
    elif action.type is None or action.type is str:
        text = "text"
    elif action.type in (int, float):
        text = {int: "an integer", float: "a number"}[action.type]
    else:
        text = _allowed(action.type)
    if isinstance(action, argparse._AppendAction):
        text += " (repeatable)"
    if action.nargs == argparse.OPTIONAL and action.option_strings and action.const is not None:
        text += f"; the flag alone: {code(action.const)}"
    return text


def _allowed(kind) -> str:
    """The values a checking type accepts, as its own error message states them
    (``must be an integer in 0..2147483647, got '?'``)."""
    try:
        kind("?")
    except (argparse.ArgumentTypeError, ValueError, TypeError) as exc:
        text = str(exc)
        if text.startswith("must be ") and ", got " in text:
            return text[len("must be "):text.rindex(", got ")]
    return getattr(kind, "__name__", "text")


def _default_text(action: argparse.Action) -> str:
    default = action.default
    if default is argparse.SUPPRESS:
        return "none"
    if action.nargs == 0 and not isinstance(action, argparse._CountAction):
        return "off" if default in (False, None) else code(default)
    if default is None or default == []:
        return "none"
    if default == "":
        return "`''` (empty)"
    return code(default)


def _help_text(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """The help as ``--help`` shows it (``%(default)s`` and the like expanded)."""
    params = {k: v for k, v in vars(action).items() if v is not argparse.SUPPRESS}
    params["prog"] = parser.prog
    if params.get("choices") is not None:
        params["choices"] = ", ".join(map(str, params["choices"]))
    return (action.help or "") % params


def flags_table(parser: argparse.ArgumentParser, leave_out: set[str] = frozenset()) -> str:
    """One row per flag and positional argument, but those whose dest is in ``leave_out``."""
    rows = [[code(_invocation(a, first_only=False)), _type_text(a), _default_text(a),
             _help_text(parser, a)]
            for a in parser._actions if a.help is not argparse.SUPPRESS and a.dest not in leave_out]
    return table(["flag", "takes", "default", "what it does"], rows)


def command_section(name: str, purpose: str, common: set[str]) -> str:
    """A subcommand's section; its table leaves out the ``common`` flags (their own table)."""
    module, parser = command_parser(name)
    return "\n\n".join([
        f"## `lightplace {name}`",
        f"{purpose[0].upper()}{purpose[1:]}.",
        "```text\n" + usage(parser) + "\n```",
        docstring_markdown(module.__doc__),
        flags_table(parser, common),
    ])


def render() -> str:
    from lightplace_ros import cli
    from lightplace_ros.cli.boundary import Parser
    top = Parser(prog="lightplace")
    top.add_argument("--version", action="version", version="lightplace VERSION",
                     help="print the installed version and exit")
    cli.add_common_arguments(top)
    index = table(["command", "what it does"],
                  [[f"[`{name}`](#lightplace-{name})", purpose]
                   for name, (_, purpose) in cli.SUBCOMMANDS.items()])
    parts = [
        generated_line(COMMAND, "the argparse parsers and module docstrings of lightplace_ros/cli/"),
        "# Command reference",
        "For anyone running `lightplace`: every subcommand's flags, with their types, defaults "
        "and help (as `--help` shows them), and its behaviour contract: what it prints, what it "
        f"writes, how it ends. The rules every command shares are in [{SHARED_RULES}]"
        f"({SHARED_RULES}).",
        index,
        "## Common flags",
        "Accepted by every subcommand, before or after its name "
        "(`lightplace -q graph` = `lightplace graph -q`).",
        flags_table(top),
    ] + [command_section(name, purpose, {a.dest for a in top._actions}) for name, (_, purpose) in cli.SUBCOMMANDS.items()]
    return "\n\n".join(parts) + "\n"


main = page_main(OUTPUT, render)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
