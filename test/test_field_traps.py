"""The field-day traps the docs found (issue 35), without a ROS graph: the real robot's ROS
domain, the operator's --domain-id, the Foxglove view's bind address, the config folder made
by a command of its own, and field.launch.py's arguments (defaults and descriptions)."""
from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

from lightplace_ros.cli import checks, main
from lightplace_ros.cli.boundary import CommandFailed, UsageError

ROOT = Path(__file__).resolve().parent.parent


def test_the_robot_falls_back_to_domain_0_and_a_rehearsal_to_its_own(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    assert checks.requested_domain_id(None, fallback=0) == 0
    assert checks.requested_domain_id(17, fallback=0) == 17
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert checks.requested_domain_id(None, fallback=0) == 42
    assert checks.requested_domain_id(None) == 42
    monkeypatch.setenv("ROS_DOMAIN_ID", "")
    assert checks.requested_domain_id(None, fallback=0) == 0
    assert 0 <= checks.requested_domain_id(None) <= 232     # random, isolated


class _Launcher:
    """Stands in for the launcher: records the domain and fails at once."""
    domains: list[int] = []

    def __init__(self, nodes, *, domain_id, **_):
        self.domains.append(domain_id)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, timeout=None):
        from types import SimpleNamespace
        return SimpleNamespace(ok=False, message="stand-in", stderr_tail="")


@pytest.mark.parametrize("command, expected", [("field", 0), ("rehearse", None)])
def test_field_runs_in_domain_0_like_the_driver_rehearse_in_its_own(
        monkeypatch, tmp_path, capsys, command, expected):
    import lightplace_ros.launcher as launcher
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    assert main(["config", "init", "--config-dir", str(tmp_path / "config")]) == 0
    monkeypatch.setenv("LIGHTPLACE_CONFIG_DIR", str(tmp_path / "config"))
    monkeypatch.setattr(launcher, "Launcher", _Launcher)
    _Launcher.domains = []
    # the workstation's half: a real run checks the robot's serial device before it starts
    part = ["--part", "workstation"] if command == "field" else []
    code = main([command, "--runs-dir", str(tmp_path), "--steps", "2", *part])
    assert code == 1                                  # the stand-in launcher failed the run
    err = capsys.readouterr().err
    (domain,) = _Launcher.domains
    if expected is None:
        assert "a rehearsal is isolated" in err
    else:
        assert domain == expected
        assert "ROS_DOMAIN_ID=0 (ROS's default, as the Kobuki driver beside it" in err
        assert "lightplace operator --domain-id 0 --params-file" in err
    assert f"lightplace resume --domain-id {domain}" in err


def test_field_and_rehearse_help_say_which_domain():
    from lightplace_ros.cli import field, rehearse
    from lightplace_ros.cli.boundary import Parser
    for module, words in ((field, "else 0, ROS's default"), (rehearse, "random")):
        parser = Parser(prog="x")
        module.add_arguments(parser)
        action = next(a for a in parser._actions if "--domain-id" in a.option_strings)
        assert words in action.help


def test_operator_takes_domain_id(monkeypatch):
    from lightplace_ros import operator_prompt
    seen = {}
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.setattr(operator_prompt, "main",
                        lambda argv: seen.setdefault("domain", os.environ["ROS_DOMAIN_ID"]) and 0)
    assert main(["operator", "--domain-id", "7"]) == 0
    assert seen["domain"] == "7"


def test_foxglove_bind_beyond_localhost_needs_the_explicit_flag():
    from lightplace_ros.field_graph import foxglove_line, foxglove_refusal
    assert foxglove_refusal("127.0.0.1", False, "--x") is None
    assert foxglove_refusal("::1", False, "--x") is None
    assert foxglove_refusal("localhost", False, "--x") is None
    refusal = foxglove_refusal("0.0.0.0", False, "--foxglove-allow-remote")
    assert "no token" in refusal and "--foxglove-allow-remote" in refusal
    assert foxglove_refusal("0.0.0.0", True, "--x") is None
    assert "WARNING" in foxglove_line("0.0.0.0", 8765)
    assert "WARNING" not in foxglove_line("127.0.0.1", 8765)


def test_foxglove_bind_reaches_the_bridge_node(tmp_path):
    from lightplace_ros.core.params import params_file
    from lightplace_ros.field_graph import FieldOptions, field_nodes, node_parameters, prepare_run
    options = FieldOptions(rehearsal=True, foxglove_port=0, foxglove_bind="0.0.0.0")
    run = prepare_run(params_file("field.yaml"), options, tmp_path)
    bridge = next(n for n in field_nodes(run.options) if n.name == "foxglove_bridge")
    assert node_parameters(run, bridge)["host"] == "0.0.0.0"


def test_foxglove_flags_are_checked_before_any_work(tmp_path):
    from lightplace_ros.cli.field import foxglove_bind
    from types import SimpleNamespace
    args = SimpleNamespace(foxglove=8765, foxglove_bind="0.0.0.0", foxglove_allow_remote=False)
    with pytest.raises(UsageError, match="--foxglove-allow-remote"):
        foxglove_bind(args)
    assert foxglove_bind(SimpleNamespace(foxglove=8765, foxglove_bind="0.0.0.0",
                                         foxglove_allow_remote=True)) == "0.0.0.0"
    with pytest.raises(UsageError, match="add --foxglove"):
        foxglove_bind(SimpleNamespace(foxglove=None, foxglove_bind="0.0.0.0",
                                      foxglove_allow_remote=True))


def test_config_init_makes_the_folder_and_says_which_files(tmp_path, capsys):
    from lightplace_ros.core.params import read_yaml
    from lightplace_ros.field_config import field_params_file
    folder = tmp_path / "cfg"
    assert main(["config", "init", "--config-dir", str(folder)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"wrote {folder / 'field.yaml'}", f"wrote {folder / 'levels' / 'field.yaml'}",
                     f"wrote {folder / 'levels' / 'field-no-unknown.yaml'}"]
    level = read_yaml(folder / "field.yaml")["/**"]["ros__parameters"]["level"]
    assert Path(level) == folder / "levels" / "field.yaml"
    assert field_params_file(folder) == folder / "field.yaml"
    (folder / "field.yaml").write_text((folder / "field.yaml").read_text() + "# mine\n")
    assert main(["config", "init", "--config-dir", str(folder)]) == 0
    assert capsys.readouterr().out.startswith(f"kept {folder / 'field.yaml'} (already there)")
    assert (folder / "field.yaml").read_text().endswith("# mine\n")


def test_config_init_in_an_unwritable_place_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(CommandFailed):
        from lightplace_ros.cli import config
        from types import SimpleNamespace
        config.run(SimpleNamespace(action="init", config_dir=str(blocker / "sub")))


def test_field_launch_declares_every_argument_with_a_default_and_a_description():
    from lightplace_ros.docs_gen.launch_arguments import declared_arguments
    declared = declared_arguments(ROOT / "launch" / "field.launch.py")
    for name, (default, description) in declared.items():
        assert len(description) > 10, name
    assert declared["web_bind"][0] == "127.0.0.1" and declared["part"][0] == "all"
    # the operator page's and the live view's addresses can be set under ros2 launch
    assert {"web_bind", "web_port", "foxglove_port", "foxglove_bind", "foxglove_allow_remote",
            "resume", "runs_dir", "rehearsal"} <= set(declared)
