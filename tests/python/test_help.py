"""Every command's --help works (argparse formats help strings with %: a bare '95 %' crashed it)."""

from __future__ import annotations

import argparse

import pytest

from vsplan.cli import build_parser, main


def _subcommands(parser: argparse.ArgumentParser) -> list[list[str]]:
    out: list[list[str]] = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append([name])
                out.extend([name, *rest] for rest in _subcommands(sub))
    return out


COMMANDS = _subcommands(build_parser())


def test_every_command_is_listed():
    names = {c[0] for c in COMMANDS}
    assert {"demo", "plan", "evaluate", "validate", "pbvs", "map", "replan", "calibrate", "experiment",
            "models"} <= names


@pytest.mark.parametrize("command", [[]] + COMMANDS, ids=lambda c: " ".join(c) or "vsplan")
def test_help_works(command, capsys):
    with pytest.raises(SystemExit) as e:
        main([*command, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: vsplan")
