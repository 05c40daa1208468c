"""``docs/reference/field-files.md``: the field params file and the field level file as the
package ships them (``params/field.yaml``, ``params/levels/field.yaml``), with an index of
their keys, generated from the files themselves so the page cannot drift from them.

``lightplace config init`` copies both into the config folder, where they are edited.
"""
from __future__ import annotations

import sys

import yaml

from lightplace_ros.docs_gen.markdown import REFERENCE, ROOT, cell, generated_line, page_main, table

OUTPUT = REFERENCE / "field-files.md"
COMMAND = "python -m lightplace_ros.docs_gen.field_files"
PARAMS = ROOT / "params" / "field.yaml"
LEVEL = ROOT / "params" / "levels" / "field.yaml"


def _value(value) -> str:
    if isinstance(value, list):
        return f"`{yaml.safe_dump(value, default_flow_style=True).strip()}`"
    return f"`{value!r}`" if isinstance(value, str) else f"`{value}`"


def _params_rows(data: dict) -> list[list[str]]:
    rows = []
    for section, body in data.items():
        where = "every node" if section == "/**" else f"node `{section}`"
        for key, value in ((body or {}).get("ros__parameters") or {}).items():
            rows.append([f"`{key}`", where, _value(value)])
    return rows


def render() -> str:
    params_text = PARAMS.read_text(encoding="utf-8")
    level_text = LEVEL.read_text(encoding="utf-8")
    params = yaml.safe_load(params_text)
    level = yaml.safe_load(level_text)
    sections = [s for s in params if s != "/**"]
    parts = [
        generated_line(COMMAND, "params/field.yaml and params/levels/field.yaml"),
        "",
        "# The field files: params file and level file",
        "",
        "For whoever edits the field settings: the two files a field run reads, as the package "
        "ships them. `lightplace config init` copies them into the config folder "
        "(`~/.config/lightplace/field.yaml` and `levels/field.yaml`; where the folder is: "
        "[../glossary.md](../glossary.md)), where they are edited; the copy's `level:` names the "
        "folder's level file. It also copies the paper's other room, "
        "`levels/field-no-unknown.yaml` (`--level field-no-unknown`: the same grid and keys, five "
        "configured lights and no unknown ones), where the same measured boxes and target lights "
        "go. The field day step by step: [../field-day.md](../field-day.md).",
        "",
        "## The params file: `field.yaml`",
        "",
        "A ROS 2 params file: `/**` holds the mission settings every node reads, each other "
        f"section one node's parameters ({', '.join(f'`{s}`' for s in sections)}). A parameter "
        "not listed here keeps the node's default; every node's parameters, with their defaults "
        "and ranges (`serial_lux`'s `line_format` among them), are in [nodes.md](nodes.md): add "
        "one under its node's `ros__parameters`.",
        "",
        table(["key", "read by", "shipped value"], _params_rows(params)),
        "",
        "```yaml",
        params_text.rstrip("\n"),
        "```",
        "",
        "## The level file: `levels/field.yaml`",
        "",
        f"The room: grid ({cell(str(level.get('grid')))} cells of {level.get('spacing')} m), "
        f"boxes, lights. `n_configured_lights` ({level.get('n_configured_lights')}) is how many "
        "lights the robot asks the operator to place; `obstacles:` and `target_lights:` list the "
        "measured layout (format: `params/levels/README.md`), else it is drawn from `env_seed`.",
        "",
        table(["key", "shipped value"], [[f"`{k}`", _value(v)] for k, v in level.items()]),
        "",
        "```yaml",
        level_text.rstrip("\n"),
        "```",
        "",
    ]
    return "\n".join(parts)


main = page_main(OUTPUT, render)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
