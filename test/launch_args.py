"""The arguments a launch file declares, read with ``ast`` (the jazzy ``launch`` packages are
not installed on the pip path): name -> (default as source text, description)."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _text(node: ast.AST | None) -> str:
    if node is None:
        return ""
    if isinstance(node, ast.Constant):
        return str(node.value)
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
    """Every argument ``launch_file`` declares, also those it imports from
    ``lightplace_ros.launch_rules`` (``PART_ARGUMENT``)."""
    tree = ast.parse(launch_file.read_text(encoding="utf-8"))
    found = _declared_in(tree)
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and node.module == "lightplace_ros.launch_rules" for alias in node.names}
    rules = ast.parse((ROOT / "lightplace_ros" / "launch_rules.py").read_text(encoding="utf-8"))
    for node in rules.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") in imported
                                                for t in node.targets):
            found.update(_declared_in(node))
    return found
