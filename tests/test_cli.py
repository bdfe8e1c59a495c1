"""The command registry: every command module is listed, and a listed one that is missing
is an error, not a command silently left out of ``gesturegen --help``."""

from __future__ import annotations

from pathlib import Path

import pytest

import gesturegen.cli as cli

CLI_DIR = Path(cli.__file__).parent


def test_every_command_module_is_registered_and_every_command_has_a_module():
    # a module whose name starts with "_" is a helper of the commands (their shared switches)
    modules = {p.stem for p in CLI_DIR.glob("*.py") if not p.stem.startswith("_")}
    assert set(cli.COMMANDS) == modules


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name.replace("_", "-") in out


def test_a_missing_command_module_fails_the_parser(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", cli.COMMANDS + ("no_such_command",))
    with pytest.raises(ModuleNotFoundError, match="no_such_command"):
        cli.build_parser()


def test_the_readme_names_a_function_for_every_command():
    import re

    import gesturegen as gg

    readme = (CLI_DIR.parents[2] / "README.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `([a-z -/]+)` \| (.+) \|$", readme, flags=re.M))
    listed = {name.strip() for key in rows for name in key.split("/")}
    assert {c.replace("_", "-") for c in cli.COMMANDS} - {n.split()[0] for n in listed} == set()
    named = set(re.findall(r"`gg\.([a-z_]+)\(", " ".join(rows.values())))
    assert named and all(callable(getattr(gg, name)) for name in named)
