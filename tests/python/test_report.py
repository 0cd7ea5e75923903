"""Reports: JSON without NaN, the trajectory CSV round trip and its checks, the overwrite
guard, the HTML page."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vsplan import report


def test_jsonable_and_dumps():
    doc = {"a": np.arange(3), "b": np.float64(0.5), "c": float("nan"), "d": (1, np.int64(2)), "e": np.bool_(True),
           "f": {"g": np.eye(2)}}
    out = json.loads(report.dumps(doc))
    assert out == {"a": [0, 1, 2], "b": 0.5, "c": None, "d": [1, 2], "e": True, "f": {"g": [[1.0, 0.0], [0.0, 1.0]]}}


def test_versions():
    v = report.versions()
    assert set(v) >= {"vsplan", "numpy", "python"} and v["numpy"] == np.__version__


def test_trajectory_round_trip(tmp_path):
    q = np.random.default_rng(0).normal(size=(7, 6))
    p = report.write_trajectory(tmp_path / "t.csv", q, 0.05)
    assert p.read_text().splitlines()[0] == "t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad"
    np.testing.assert_array_equal(report.read_trajectory(p, 6, 0.05), q)   # full precision
    # Without a header or time column.
    np.savetxt(tmp_path / "plain.csv", q, delimiter=",", fmt="%.17g")
    np.testing.assert_array_equal(report.read_trajectory(tmp_path / "plain.csv", 6, 0.05), q)


def test_trajectory_checks(tmp_path):
    q = np.zeros((4, 6))
    p = report.write_trajectory(tmp_path / "t.csv", q, 0.05)
    with pytest.raises(ValueError, match="steps of tau = 0.1 s"):
        report.read_trajectory(p, 6, 0.1)
    with pytest.raises(ValueError, match="expected 7 joint columns"):
        report.read_trajectory(p, 7, 0.05)
    (tmp_path / "one.csv").write_text("t_s,q1_rad\n0,1\n")
    with pytest.raises(ValueError, match="at least 2 rows"):
        report.read_trajectory(tmp_path / "one.csv", 1, 0.05)
    (tmp_path / "ragged.csv").write_text("1,2\n1,2,3\n")
    with pytest.raises(ValueError, match=r"ragged\.csv:2: expected 2 columns like the rows before, got 3"):
        report.read_trajectory(tmp_path / "ragged.csv", 2, 0.05)
    (tmp_path / "text.csv").write_text("1,2\n1,x\n")
    with pytest.raises(ValueError, match=r"text\.csv:2: column 2: expected a number, got 'x'"):
        report.read_trajectory(tmp_path / "text.csv", 2, 0.05)
    with pytest.raises(ValueError, match="no such trajectory file"):
        report.read_trajectory(tmp_path / "none.csv", 6, 0.05)


def test_check_writable(tmp_path):
    report.check_writable(tmp_path / "new", ["a.json"], force=False)
    (tmp_path / "a.json").write_text("{}")
    with pytest.raises(report.OutputExists, match="a.json: exists; not overwritten without --force"):
        report.check_writable(tmp_path, ["b.png", "a.json"], force=False)
    report.check_writable(tmp_path, ["a.json"], force=True)
    with pytest.raises(report.OutputExists, match="is a file"):
        report.check_writable(tmp_path / "a.json", ["x"], force=True)


def test_html(tmp_path):
    doc = {"scenario": {"name": "t", "description": "a <test>", "robot": "puma560", "box_half_width_m": [0.0025] * 3},
           "seed": 4, "plan": {"count": 3, "best": 1},
           "prediction": {"truncation": 0.8513, "exact": 0.8399},
           "montecarlo": {"runs": 100, "success_rate": 0.86, "confidence_interval": [0.78, 0.91]},
           "pbvs": {"prediction": {"truncation": 0.5, "exact": 0.49},
                    "montecarlo": {"success_rate": 0.47, "confidence_interval": [0.4, 0.55]}},
           "comparison": {"planned_final_std_mm": [0.9, 1.1, 1.6], "pbvs_final_std_mm": [1.5, 2.0, 3.1]},
           "versions": {"vsplan": "0.1.0", "numpy": "x", "python": "3.11"}}
    page = report.write_html(tmp_path / "r.html", doc, {"Fig A": "a.png"}).read_text()
    for s in ("85.1 %", "84.0 %", "86.0 % [78.0, 91.0]", "47.0 %", "0.90, 1.10, 1.60", 'src="a.png"', "Fig A",
              "a &lt;test&gt;", "&plusmn;2.5"):
        assert s in page, s


def test_one_page_template_and_one_style():
    """The report, the map and the experiment pages come from report.html_page: one <style> in the
    package (report.PAGE_STYLE), one <!DOCTYPE."""
    from pathlib import Path

    from vsplan import report as R

    src = Path(__file__).resolve().parents[2] / "python" / "vsplan"
    texts = {p.name: p.read_text(encoding="utf-8") for p in src.glob("*.py")}
    assert [n for n, t in texts.items() if "<style>" in t] == ["report.py"]
    assert sum(t.count("<!DOCTYPE html>") for t in texts.values()) == 1
    page = R.html_page("a <b>", "<p>x</p>", scripts=["plotly.min.js"])
    assert R.PAGE_STYLE in page and "<title>a &lt;b&gt;</title>" in page and 'src="plotly.min.js"' in page
