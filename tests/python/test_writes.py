"""Writes that cannot lose a user's file (issue 26): every write through a temporary file and a
rename (a write error half way leaves the old file, with a message in words); `calibrate --write`
edits TOML keys, not lines (strings that look like sections, CRLF, comments, dotted and quoted
keys), refusing what it cannot edit faithfully; nothing written through a symbolic link or outside
the output folder; `--figure` not overwritten without --force."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import vsplan
from vsplan import calibrate, files, toml_edit
from vsplan.cli import main


# ---------------------------------------------------------------- the atomic writer

def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "keep.txt"
    path.write_text("the user's file\n")

    def half(f):
        f.write(b"partial")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match=r"keep.txt: no space left on the device \(ENOSPC\); .*keep.txt was left unchanged"):
        files.write_atomic(path, half)
    assert path.read_text() == "the user's file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]   # no temporary file left


def test_a_file_size_limit_half_way_keeps_the_scenario(tmp_path):
    """`ulimit -f 8`: calibrate --write on a large scenario fails with a message, the file intact."""
    sc = tmp_path / "big.toml"
    text = vsplan.scenario.default_path().read_text() + "".join(f"# padding line {i} {'x' * 60}\n" for i in range(400))
    sc.write_text(text)
    log = tmp_path / "camera.csv"
    model = vsplan.scenario.load_default().model()
    calibrate.record_camera_log(model, calibrate.calibration_configurations(model, count=8, seed=2), repeats=6,
                                seed=2, path=log)
    code = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192))
        from vsplan.cli import main
        sys.exit(main(["calibrate", "camera", {str(log)!r}, "--write", {str(sc)!r}, "--force"]))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "file too large" in r.stderr and "big.toml was left unchanged" in r.stderr and "[Errno" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert sc.read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml", "camera.csv"]


def test_no_write_through_a_symbolic_link(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "plan.json"
    victim.write_text("not yours\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").symlink_to(victim)
    (out / "trajectory.csv").symlink_to(outside / "created.csv")   # dangling
    for force in ([], ["--force"]):
        assert main(["plan", "--candidates", "1", "--check", "0", "-o", str(out)] + force) == 2
        err = capsys.readouterr().err
        assert "is a symbolic link" in err
    assert victim.read_text() == "not yours\n" and not (outside / "created.csv").exists()
    with pytest.raises(files.OutputExists, match="symbolic link"):
        files.write_atomic(out / "plan.json", "x")


def test_bare_errno_messages_are_words(tmp_path, capsys):
    assert main(["plan", "--candidates", "1", "--check", "0", "-o", "/proc/vsplan-x"]) == 2
    err = capsys.readouterr().err
    assert "[Errno" not in err and "/proc/vsplan-x" in err


# ---------------------------------------------------------------- the TOML key editor

def test_keys_not_lines():
    text = ('name = """\n[motion]\njoint_noise_std_deg = [9, 9]\n"""\n'
            '[motion]\ntau_s = 0.05\njoint_noise_std_deg = [1.0, 2.0]\n')
    new, changed = toml_edit.set_keys(text, {("motion", "joint_noise_std_deg"): [0.5, 0.25]}, force=True)
    doc = tomllib.loads(new)
    assert doc["motion"]["joint_noise_std_deg"] == [0.5, 0.25] and "[9, 9]" in doc["name"]
    assert changed == ["motion.joint_noise_std_deg"]


def test_crlf_comments_and_layout_kept():
    text = ("# head\r\n[camera]\r\nk_xy = 0.005 # fitted\r\nk_z = [\r\n  0.1, # first\r\n  0.2,  # second\r\n]\r\n"
            "\r\n[motion]\r\ntau_s = 0.05\r\n")
    new, changed = toml_edit.set_keys(text, {("camera", "k_xy"): 0.007, ("camera", "k_z"): [0.3, 0.4],
                                             ("camera", "k_rz"): 0.5, ("lqg", "alpha"): 2.0}, force=True)
    assert "\n" not in new.replace("\r\n", "")             # every line still ends CRLF
    assert "# fitted" in new and "# first" in new and "# second" in new and "# head" in new
    assert "  0.3, # first\r\n  0.4,  # second" in new
    doc = tomllib.loads(new)
    assert doc["camera"] == {"k_xy": 0.007, "k_z": [0.3, 0.4], "k_rz": 0.5} and doc["lqg"] == {"alpha": 2.0}
    assert doc["motion"] == {"tau_s": 0.05}
    same, changed = toml_edit.set_keys(new, {("camera", "k_xy"): 0.007})
    assert same == new and changed == []


def test_dotted_and_quoted_keys():
    text = 'motion.tau_s = 0.05\n"camera".k_xy = 0.1\n[lqg]\n"alpha" = 1.0\n'
    new, changed = toml_edit.set_keys(text, {("motion", "joint_noise_std_deg"): [1.0], ("camera", "k_xy"): 0.2,
                                             ("lqg", "alpha"): 3.0}, force=True)
    doc = tomllib.loads(new)
    assert doc == {"motion": {"tau_s": 0.05, "joint_noise_std_deg": [1.0]}, "camera": {"k_xy": 0.2}, "lqg": {"alpha": 3.0}}


@pytest.mark.parametrize("text,match", [
    ("motion = { tau_s = 0.05 }\n", r"motion.joint_noise_std_deg: set inside the inline table motion"),
    ("[motion]\njoint_noise_std_deg = [\n 1.0, # a\n 2.0,\n]\n", r":2: motion.joint_noise_std_deg: an array with comments"),
    ("[[motion]]\ntau_s = 1\n", r"motion: is not a table"),
    ("[motion]\ntau_s = \n", r"not valid TOML"),
])
def test_what_cannot_be_edited_faithfully_is_refused(text, match):
    with pytest.raises(ValueError, match=match):
        toml_edit.set_keys(text, {("motion", "joint_noise_std_deg"): [0.5, 0.25, 0.125]}, force=True, source="s.toml")


def test_an_existing_value_needs_force():
    with pytest.raises(ValueError, match=r"s.toml: camera.k_xy: already set to 0.005; give --force"):
        toml_edit.set_keys("[camera]\nk_xy = 0.005\n", {("camera", "k_xy"): 0.007}, source="s.toml")


def test_calibrate_write_end_to_end_keeps_crlf_and_figure_needs_force(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_bytes(vsplan.scenario.default_path().read_text().replace("\n", "\r\n").encode())
    log = tmp_path / "camera.csv"
    model = vsplan.scenario.load_default().model()
    calibrate.record_camera_log(model, calibrate.calibration_configurations(model, count=8, seed=2), repeats=6,
                                seed=2, path=log)
    fig = tmp_path / "fit.png"
    fig.write_bytes(b"old")
    assert main(["calibrate", "camera", str(log), "--write", str(sc), "--figure", str(fig)]) == 2
    assert "fit.png: exists; not overwritten without --force" in capsys.readouterr().err
    assert fig.read_bytes() == b"old"
    assert main(["calibrate", "camera", str(log), "--write", str(sc), "--figure", str(fig), "--force"]) == 0
    new = sc.read_bytes().decode()
    assert "\n" not in new.replace("\r\n", "") and fig.read_bytes()[:4] == b"\x89PNG"
    assert vsplan.scenario.load(sc).camera_noise["k_xy"] != vsplan.scenario.load_default().camera_noise["k_xy"]


# ---------------------------------------------------------------- calibration refuses degenerate data

def test_stale_camera_frames_are_refused(tmp_path, capsys):
    model = vsplan.scenario.load_default().model()
    qs = calibrate.calibration_configurations(model, count=8, seed=2)
    groups = calibrate.record_camera_log(model, qs, repeats=6, seed=2)
    stale = [np.repeat(g[:1], 6, axis=0) for g in groups]       # the first frame, repeated
    with pytest.raises(ValueError, match=r"measurements\[0\]: 5 of its 6 measurements repeat an earlier one exactly"):
        vsplan.calibrate_camera(stale)
    rounded = [np.round(g, 3) for g in groups]                  # written with too few digits
    rounded[0][:, 3] = 0.25
    with pytest.raises(ValueError, match=r"measurements\[0\]: rx_rad does not vary"):
        vsplan.calibrate_camera(rounded)
    with pytest.raises(ValueError, match=r"2 independent measurements .* expected at least 7"):
        vsplan.calibrate_camera([g[:2] for g in groups[:2]])
    path = tmp_path / "stale.csv"
    calibrate.write_camera_log(path, stale)
    sc = tmp_path / "s.toml"
    sc.write_text(vsplan.scenario.default_path().read_text())
    before = sc.read_text()
    assert main(["calibrate", "camera", str(path), "--write", str(sc)]) == 2
    assert "stale frames" in capsys.readouterr().err and sc.read_text() == before


def test_huge_values_and_junk_in_logs(tmp_path):
    p = tmp_path / "j.csv"
    p.write_text("t_s,q1_rad,qd1_rad_s\n0.0,0.1,0.0\n0.05,1e300,0.0\n0.1,0.2,0.0\n")
    with pytest.raises(ValueError, match=r"j.csv:3: q1_rad: expected a number of magnitude at most 1e\+12"):
        calibrate.read_joint_log(p)
    p.write_text("t_s,q1_rad,qd1_rad_s\n0.0," + "\x01junk" * 20000 + ",0.0\n")
    with pytest.raises(ValueError) as e:
        calibrate.read_joint_log(p)
    assert len(str(e.value)) < 200 and "characters)" in str(e.value)
    p.write_bytes("t_s,q1_rad,qd1_rad_s\n".encode("utf-16"))
    with pytest.raises(ValueError, match=r"j.csv: line 1: the log file is not UTF-8 text .*UTF-16"):
        calibrate.read_joint_log(p)
    fifo = tmp_path / "f.csv"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=r"f.csv: not a regular file"):
        calibrate.read_camera_log(fifo)
    with pytest.raises(ValueError, match=r"missing.csv: no such log file"):
        calibrate.read_camera_log(tmp_path / "missing.csv")


@pytest.mark.parametrize("seed", [str(2**64 - 1), "-1"])
def test_a_bad_seed_blames_the_option_not_the_scenario(seed, capsys, tmp_path):
    assert main(["plan", "--seed", seed, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vsplan plan: error: --seed: expected an integer from 0 to 9223372036854775807")
    assert "paper.toml" not in err and not (tmp_path / "out").exists()


def test_a_figure_in_a_missing_folder_is_named_in_words(tmp_path, capsys):
    model = vsplan.scenario.load_default().model()
    log = tmp_path / "camera.csv"
    calibrate.record_camera_log(model, calibrate.calibration_configurations(model, count=8, seed=2), repeats=6,
                                seed=2, path=log)
    assert main(["calibrate", "camera", str(log), "--figure", "/nonexistent-vsplan/x.png"]) == 2
    err = capsys.readouterr().err
    assert "[Errno" not in err and "/nonexistent-vsplan/x.png: no such file or folder" in err, err
