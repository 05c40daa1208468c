"""Markdown pieces shared by the generators: the generated line, docstrings, tables, writing.

Everything here builds text from its arguments only (no terminal width, no clock, no paths of
this machine), so a page regenerates byte for byte.
"""
from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "docs" / "reference"


def generated_line(command: str, source: str) -> str:
    """The first line of a generated page: that it is generated, from what and by which
    command."""
    return (f"<!-- generated from {source} by `{command}` (or `python -m lightplace_ros.docs_gen`)"
            f": do not edit, run that command -->")


def docstring_markdown(doc: str | None) -> str:
    """A module docstring as Markdown: ````x```` becomes `x`, an indented block a code block."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out: list[str] = []
    prose: list[str] = []       # the prose lines since the last code block
    in_code = False

    def flush_prose() -> None:
        # ``x`` as `x` over the whole run of prose lines: a span may wrap onto the next line
        if prose:
            out.extend(re.sub(r"``(.+?)``", r"`\1`", "\n".join(prose), flags=re.S).split("\n"))
            prose.clear()
    for i, line in enumerate(lines):
        indented = line.startswith("    ")
        if indented and not in_code and (i == 0 or not lines[i - 1].strip()):
            flush_prose()
            out.append("```")
            in_code = True
        elif in_code and line.strip() and not indented:
            while not out[-1]:
                out.pop()
            out += ["```", ""]
            in_code = False
        if in_code:
            out.append(line[4:])
        else:
            prose.append(line)
    flush_prose()
    if in_code:
        out.append("```")
    return "\n".join(out).strip()


def first_paragraph(doc: str | None) -> str:
    """The first paragraph of a docstring, as Markdown."""
    return docstring_markdown(doc).split("\n\n")[0]


def cell(text: str) -> str:
    """``text`` fit for one Markdown table cell (one line, pipes escaped)."""
    return " ".join(str(text).split()).replace("|", "\\|")


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(value) for value in row) + " |" for row in rows]
    return "\n".join(lines)


def code(text) -> str:
    """``text`` as inline code (a backtick inside it is doubled around)."""
    text = str(text)
    return f"`` {text} ``" if "`" in text else f"`{text}`"


def write_page(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


def page_main(path: Path, render: Callable[[], str]) -> Callable[[list[str] | None], int]:
    """The ``main(argv)`` of a generator of one page: writes ``render()`` to ``path``."""
    def main(argv: list[str] | None = None) -> int:
        write_page(path, render())
        return 0
    return main
