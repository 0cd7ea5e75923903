"""The readers on bad input: scenario files and trajectory CSVs, from Python, the command line
and the C interface alike. Each gets a clear error naming the input (ValueError, exit 2, an
error string), never a hang, a crash or a silently dropped row."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import cli, report
from vsplan import scenario as S

from conftest import c_create

HERE = Path(__file__).resolve().parent
SMALL = HERE.parent / "data" / "scenarios" / "small.toml"
PAPER = vsplan.scenario.default_path()


def run_cli(*args: str) -> tuple[int, str]:
    err, out = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(out):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue().strip()


def csv_error(path: Path, dof: int = 6, tau: float = 0.05) -> str:
    with pytest.raises(ValueError) as e:
        report.read_trajectory(path, dof, tau)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg, msg
    return msg


# ---------------------------------------------------------------- trajectory CSV


def test_headerless_csv_with_a_nan_first_row_is_refused_not_dropped(tmp_path, c_lib):
    p = tmp_path / "nan.csv"
    p.write_text("nan,0,0,0,0,0\n0,0,0,0,0,0\n0,0,0,0,0,0\n")
    assert f"{p}:1: column 1: expected a finite number, got 'nan'" in csv_error(p)
    ok, msg = c_create(c_lib, PAPER, p)
    assert not ok and f"{p}:1: column 1: expected a finite number" in msg
    p.write_text("t_s,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.05,0,inf,0,0,0,0\n")
    assert f"{p}:3: column 3: expected a finite number, got 'inf'" in csv_error(p)


def test_header_only_empty_and_bom_csv(tmp_path, c_lib):
    p = tmp_path / "header.csv"
    p.write_text("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n")
    assert "holds only a header, no rows" in csv_error(p)
    assert "holds only a header" in c_create(c_lib, PAPER, p)[1]
    p.write_text("\n\n# a comment\n")
    assert "empty trajectory file" in csv_error(p)
    # A byte-order mark (spreadsheet exports) is skipped: the header is still a header.
    q = np.zeros((3, 6))
    report.write_trajectory(p, q, 0.05)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    np.testing.assert_array_equal(report.read_trajectory(p, 6, 0.05), q)
    p.write_bytes(b"\xef\xbb\xbf" + b"0,0,0,0,0,0\n" * 3)
    np.testing.assert_array_equal(report.read_trajectory(p, 6, 0.05), q)


def test_more_bad_csv_files(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("0,0,0,0,0,0,\n0,0,0,0,0,0,\n")
    assert "column 7: expected a number, got ''" in csv_error(p)
    p.write_text("0;0;0;0;0;0\n0;0;0;0;0;0\n")
    assert ":2: column 1: expected a number" in csv_error(p)
    p.write_bytes(b"0,0,0,0,0,0\n\x00\x00\n")
    assert "NUL" in csv_error(p)
    p.write_text("0,0,0,0,0,0\n0,0,0,0,0\n")
    assert ":2: expected 6 columns like the rows before, got 5" in csv_error(p)
    big = tmp_path / "big.csv"
    with big.open("wb") as f:
        f.truncate(65 << 20)
    assert "too large" in csv_error(big)
    assert "is a folder" in csv_error(tmp_path)
    assert "no such trajectory file" in csv_error(tmp_path / "none.csv")
    assert "not a regular file" in csv_error(Path("/dev/zero"))


# ---------------------------------------------------------------- special files


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_the_c_interface_reads_only_regular_files(tmp_path, kind):
    """A FIFO would block forever and /dev/zero never ends: both are refused at once, in a
    separate process so that a regression fails the test instead of hanging the suite."""
    if kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    else:
        path = Path("/dev/zero")
    code = f"""
import ctypes, sys
sys.path.insert(0, {str(HERE)!r})
from conftest import c_create
L = ctypes.CDLL({str(Path(vsplan.__file__).resolve().parent / "lib" / "libvsplan.so")!r})
L.vsplan_last_error.restype = ctypes.c_char_p
L.vsplan_controller_create.restype = ctypes.c_void_p
L.vsplan_controller_create.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
print(c_create(L, {str(path)!r})[1]); print(c_create(L, {str(PAPER)!r}, {str(path)!r})[1])
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert f"{path}: not a regular file" in lines[0] and "scenario file" in lines[0]
    assert f"{path}: not a regular file" in lines[1] and "trajectory file" in lines[1]
    with pytest.raises(S.ScenarioError, match="not a regular file"):
        S.load(path)
    code, msg = run_cli("plan", path, "--json", "--output", tmp_path / "o")
    assert code == 2 and "not a regular file" in msg


def test_large_and_folder_scenarios(tmp_path, c_lib):
    big = tmp_path / "big.toml"
    with big.open("wb") as f:
        f.truncate(2 << 20)
    for path, what in [(big, "too large"), (tmp_path, "is a folder")]:
        with pytest.raises(S.ScenarioError, match=what):
            S.load(path)
        ok, msg = c_create(c_lib, path)
        assert not ok and what in msg


# ---------------------------------------------------------------- scenario files


def test_deeply_nested_array_is_bad_input_naming_the_file(tmp_path, c_lib):
    p = tmp_path / "deep.toml"
    p.write_text("[scenario]\nname = " + "[" * 100000 + "]" * 100000 + "\n")
    code, msg = run_cli("plan", p, "--json", "--output", tmp_path / "o")
    assert code == 2 and f"{p}:2: not valid TOML" in msg and "recursion" not in msg
    ok, cmsg = c_create(c_lib, p)
    assert not ok and f"{p}:2: not valid TOML" in cmsg


def test_description_with_control_characters_round_trips(tmp_path):
    text = SMALL.read_text().replace('description = "The paper\'s capture, cut down for tests"',
                                     'description = "bell \\u0007 tab \\t nul \\u0000 del \\u007f quote \\" back \\\\ é"')
    p = tmp_path / "ctl.toml"
    p.write_text(text)
    s = S.load(p)
    assert "\x07" in s.description and "\x00" in s.description and "\x7f" in s.description
    t = S.load(s.save(tmp_path / "again.toml"))
    assert t.description == s.description
    assert S.loads(s.replace(scenario__name="a\nb\x01").to_toml()).name == "a\nb\x01"


def test_control_characters_in_key_names_keep_messages_on_one_line(tmp_path, c_lib):
    p = tmp_path / "key.toml"
    p.write_text(SMALL.read_text() + '\n[pbvs2]\n"a\\nb\\u0007" = 1\n')
    code, msg = run_cli("plan", p, "--json", "--output", tmp_path / "o")
    assert code == 2 and "\n" not in msg and "[pbvs2]: unknown section" in msg
    p.write_text(SMALL.read_text().replace("[pbvs]", '[pbvs]\n"ga\\nin" = 1'))
    code, msg = run_cli("plan", p, "--json", "--output", tmp_path / "o")
    assert code == 2 and "\n" not in msg and "pbvs.'ga\\x0ain': unknown key" in msg
    assert "\n" not in c_create(c_lib, p)[1]


def test_largest_documented_seed_is_accepted_everywhere(tmp_path, c_lib):
    p = tmp_path / "seed.toml"
    p.write_text(SMALL.read_text().replace("seed = 11", f"seed = {2**63 - 1}"))
    assert S.load(p).seed == 2**63 - 1
    assert c_create(c_lib, p) == (True, "")
    for bad in ("1e30", str(2**63), "-1", "1.5"):
        p.write_text(SMALL.read_text().replace("seed = 11", f"seed = {bad}"))
        with pytest.raises(S.ScenarioError, match=rf"{p}:\d+: "):
            S.load(p)
        assert not c_create(c_lib, p)[0], bad


def test_empty_output_folder_name(tmp_path, c_lib):
    code, msg = run_cli("plan", SMALL, "--json", "--output", "")
    assert code == 2 and "--output: expected a folder name, got an empty string" in msg
    p = tmp_path / "out.toml"
    p.write_text(SMALL.read_text().replace('folder = "small-out"', 'folder = "  "'))
    with pytest.raises(S.ScenarioError, match=r"output\.folder: expected a non-empty string, got '  '"):
        S.load(p)
    assert "output.folder" in c_create(c_lib, p)[1]


def test_utf16_and_binary_scenarios(tmp_path, c_lib):
    p = tmp_path / "u16.toml"
    p.write_bytes(SMALL.read_text().encode("utf-16"))
    for data in (SMALL.read_text().encode("utf-16"), bytes(range(256)) * 3):
        p.write_bytes(data)
        with pytest.raises(S.ScenarioError, match=rf"{p}"):
            S.load(p)
        ok, msg = c_create(c_lib, p)
        assert not ok and str(p) in msg
