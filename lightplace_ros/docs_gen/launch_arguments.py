"""``docs/reference/launch-arguments.md``: every argument of every ``launch/*.launch.py``, with
its default and description, read from the launch files with ``ast`` (the jazzy ``launch``
packages are not installed on the pip path, and the page must not need them), as
``ros2 launch lightplace_ros <file> --show-args`` would list them.

:func:`declared_arguments` is also what the docs' commands test checks every shown
``name:=value`` against.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

from lightplace_ros.docs_gen.markdown import REFERENCE, ROOT, cell, generated_line, page_main, table

OUTPUT = REFERENCE / "launch-arguments.md"
COMMAND = "python -m lightplace_ros.docs_gen.launch_arguments"
LAUNCH = ROOT / "launch"


def _text(node: ast.AST | None) -> str:
    if node is None:
        return ""
    if isinstance(node, ast.Constant):
        return str(node.value)
    if isinstance(node, ast.Name):
        return f"<{node.id}>"        # a value the launch file computes
    return ast.unparse(node)


def _declared_in(tree: ast.AST) -> dict[str, tuple[str, str]]:
    found = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "DeclareLaunchArgument" \
                and node.args and isinstance(node.args[0], ast.Constant):
            keywords = {k.arg: k.value for k in node.keywords}
            default = keywords.get("default_value", node.args[1] if len(node.args) > 1 else None)
            found[node.args[0].value] = (_text(default), _text(keywords.get("description")))
        # a table of (name, default, description) rows fed to DeclareLaunchArgument
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Tuple) and any(
                getattr(t, "id", "") == "arguments" for t in node.targets):
            for row in node.value.elts:
                if isinstance(row, ast.Tuple) and len(row.elts) == 3 \
                        and isinstance(row.elts[0], ast.Constant):
                    found[row.elts[0].value] = (_text(row.elts[1]), _text(row.elts[2]))
    return found


def declared_arguments(launch_file: Path) -> dict[str, tuple[str, str]]:
    """name -> (default as source text, description) of every argument ``launch_file``
    declares, also those it imports from ``lightplace_ros.launch_rules`` (``PART_ARGUMENT``)."""
    tree = ast.parse(Path(launch_file).read_text(encoding="utf-8"))
    found = _declared_in(tree)
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and node.module == "lightplace_ros.launch_rules" for alias in node.names}
    rules = ast.parse((ROOT / "lightplace_ros" / "launch_rules.py").read_text(encoding="utf-8"))
    for node in rules.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") in imported
                                                for t in node.targets):
            found.update(_declared_in(node))
    return found


def _default(text: str) -> str:
    if text == "":
        return "`''`"
    if text == "str(DEFAULT_RUNS_DIR)":
        from lightplace_ros.field_graph import DEFAULT_RUNS_DIR
        text = str(DEFAULT_RUNS_DIR)
    if text.startswith("<") and text.endswith(">"):
        return f"set in the launch file (`{text[1:-1]}`: its description says which)"
    return f"`{text}`" if "(" not in text else f"computed: `{text}`"


def render() -> str:
    parts = [generated_line(COMMAND, "launch/*.launch.py"), "",
             "# Launch arguments", "",
             "For whoever starts a graph with `ros2 launch` (a full ROS install): every argument of "
             "each launch file, with its default and what it does, as "
             "`ros2 launch lightplace_ros <file> --show-args` lists them. Give one as "
             "`name:=value`; what each launch file starts and how it ends is in its own "
             "description there and in [../install-robot.md](../install-robot.md#the-launch-files).",
             ""]
    for path in sorted(LAUNCH.glob("*.launch.py")):
        declared = declared_arguments(path)
        parts += [f"## `{path.name}`", ""]
        if not declared:
            parts += ["No arguments.", ""]
            continue
        parts += [table(["argument", "default", "what it does"],
                        [[f"`{name}`", _default(default), cell(description)]
                         for name, (default, description) in declared.items()]), ""]
    return "\n".join(parts)


main = page_main(OUTPUT, render)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
