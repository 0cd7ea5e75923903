"""`vsplan init` and `vsplan scenarios` (issue 25): a newcomer starts a scenario of their own from
a shipped one, with its comments, its own name and its own output folder, and plans with it."""

from __future__ import annotations

import json

import pytest

import vsplan
from vsplan import api, scenario
from vsplan.cli import main


def test_scenarios_lists_every_shipped_one(capsys):
    assert main(["scenarios", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    names = [s["name"] for s in doc["scenarios"]]
    assert names == scenario.shipped() and "paper" in names
    for s in doc["scenarios"]:
        assert s["description"] and s["dof"] == 6 and s["output_folder"]
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    assert all(n in text for n in names) and "vsplan init" in text


@pytest.mark.parametrize("start", scenario.shipped())
def test_init_writes_a_scenario_of_ones_own(tmp_path, monkeypatch, start):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "cell_a.toml", "--from", start, "--quiet"]) == 0
    text = (tmp_path / "cell_a.toml").read_text()
    shipped = scenario.shipped_path(start).read_text()
    assert text.startswith("# cell_a.toml: started from vsplan's shipped scenario")
    # The comments stay; the name and the output folder are its own, not the demo's.
    assert all(line in text for line in shipped.splitlines() if line.startswith("#"))
    sc = scenario.load(tmp_path / "cell_a.toml")
    assert sc.name == "cell_a" and str(sc.output) == "cell_a-output"
    ref = scenario.load(start)
    same = sc.replace(scenario__name=ref.name, output__folder=str(ref.output)).summary()
    assert {k: v for k, v in same.items() if k != "source"} == {k: v for k, v in ref.summary().items() if k != "source"}


def test_init_then_plan(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "mine.toml"]) == 0
    assert "vsplan plan mine.toml" in capsys.readouterr().out
    assert main(["plan", "mine.toml", "--candidates", "1", "--check", "0", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (tmp_path / "mine-output" / "plan.json").is_file()
    assert doc["scenario"]["name"] == "mine"


def test_init_keeps_a_users_file_and_names_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.toml").write_text("# my own work\n")
    assert main(["init", "mine.toml"]) == 2
    assert "exists" in capsys.readouterr().err
    assert (tmp_path / "mine.toml").read_text() == "# my own work\n"
    assert main(["init", "mine.toml", "--force", "--quiet"]) == 0
    assert scenario.load(tmp_path / "mine.toml").name == "mine"
    assert main(["init", "other.toml", "--from", "nope"]) == 2
    assert "--from: expected a shipped scenario" in capsys.readouterr().err
    assert main(["init", "missing/other.toml"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["init", "other.txt"]) == 2
    assert "ending in .toml" in capsys.readouterr().err
    (tmp_path / "link.toml").symlink_to(tmp_path / "elsewhere.toml")
    assert main(["init", "link.toml", "--force"]) == 2
    assert not (tmp_path / "elsewhere.toml").exists()
    with pytest.raises(ValueError, match="expected a shipped scenario"):
        api.init_scenario(tmp_path / "x.toml", start="nope")
    assert vsplan.api.list_scenarios()["command"] == "scenarios"
