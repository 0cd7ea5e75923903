"""Ctrl-C in a real terminal (a pseudo-terminal, so the progress bars are drawn): the command exits
130 within a few seconds and never aborts the process, whether the engine call under the bar can be
stopped (a Monte Carlo) or not (a plan's closed-loop check); nothing half-written is left."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="pseudo-terminals")


def _controlling_terminal() -> None:
    """In the child: its own session, with the pseudo-terminal (fd 0) as controlling terminal, so
    that a ^C typed into it reaches the whole foreground process group, as in a real terminal."""
    import fcntl
    import termios

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.setsid()
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


def _interrupt(args: list[str], out, wait_for: str, typed: bool = False,
               children: list[int] | None = None) -> tuple[int, str, float]:
    """Run `vsplan ARGS --output OUT` in a pseudo-terminal, wait for `wait_for` on it, then stop
    it: SIGINT to the command's process, or (typed) a ^C typed into the terminal, which the
    terminal sends to every process of the group (the command and any worker processes).
    `children` receives the pids of the command's child processes just before the stop."""
    master, slave = os.openpty()
    env = dict(os.environ, PYTHONUNBUFFERED="1", TERM="xterm")
    proc = subprocess.Popen([sys.executable, "-m", "vsplan", *args, "--output", str(out)], stdin=slave,
                            stdout=slave, stderr=slave, env=env, close_fds=True,
                            preexec_fn=_controlling_terminal if typed else
                            (lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)))
    os.close(slave)
    seen = [b""]

    def pump_until(done, limit: float) -> None:
        end = time.monotonic() + limit
        while not done() and time.monotonic() < end:
            r, _, _ = select.select([master], [], [], 0.1)
            if r:
                try:
                    seen[0] += os.read(master, 4096)
                except OSError:
                    return

    try:
        pump_until(lambda: wait_for.encode() in seen[0] or proc.poll() is not None, 120)
        assert wait_for.encode() in seen[0], seen[0][-2000:]
        time.sleep(1.0)
        if children is not None:
            with open(f"/proc/{proc.pid}/task/{proc.pid}/children") as f:
                children.extend(int(pid) for pid in f.read().split())
        t0 = time.monotonic()
        if typed:
            os.write(master, b"\x03")
        else:
            proc.send_signal(signal.SIGINT)
        pump_until(lambda: proc.poll() is not None, 30)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        os.close(master)
    return proc.returncode, seen[0].decode(errors="replace"), took


@pytest.mark.parametrize("args,wait_for", [
    (["pbvs", "--runs", "10000000"], "Monte Carlo"),                 # stoppable: the token stops it
    (["plan", "--candidates", "2", "--check", "100000000"], "checking"),  # not stoppable: exit at once
])
def test_ctrl_c_under_a_progress_bar(tmp_path, args, wait_for):
    out = tmp_path / "out"
    code, text, took = _interrupt(args, out, wait_for)
    assert code == 130, text[-2000:]
    assert "terminate called" not in text and "interrupted" in text
    assert took < 5.0, took
    assert not out.exists() or not any(out.iterdir())


def test_ctrl_c_stops_a_threaded_map(tmp_path):
    """Issue 26: a 27,000-target map on threads stops within a second of Ctrl-C, runs no queued
    target, exits 130 and leaves no output (it ran every queued target for 81 s before)."""
    from vsplan import scenario

    text = scenario.shipped_path("map_paper").read_text() if hasattr(scenario, "shipped_path") else \
        (scenario.default_path().parent / "map_paper.toml").read_text()
    text = text.replace("counts = [6, 6, 3]", "counts = [30, 30, 30]").replace("[montecarlo]", "[montecarlo]\nthreads = 2")
    sc = tmp_path / "big_map.toml"
    sc.write_text(text)
    out = tmp_path / "out"
    code, text, took = _interrupt(["map", str(sc), "--force"], out, "mapping")
    assert code == 130, text[-2000:]
    assert "interrupted" in text and "terminate called" not in text
    assert took < 3.0, took
    assert not out.exists() or not any(out.iterdir())


def test_ctrl_c_stops_an_experiment_and_its_worker_processes(tmp_path):
    """Issue 26: ^C typed during `vsplan experiment`'s runs on two worker processes ends it within
    seconds, exit 130, one "interrupted" and no traceback from the workers, nothing written, and no
    worker process left behind."""
    from vsplan.mujoco_arm import MujocoUnavailable, import_mujoco

    try:
        import_mujoco()
    except MujocoUnavailable as e:
        pytest.skip(f"the physics arm is unavailable here: {e}")
    import vsplan

    data = os.path.join(os.path.dirname(__file__), "..", "data", "scenarios", "small.toml")
    sc = vsplan.scenario.load(data).replace(
        planner__candidates=2, pbvs__steps=40, montecarlo__traces=0, mujoco__image_width_px=320,
        mujoco__image_height_px=240, mujoco__focal_px=[130.0, 130.0])
    path = tmp_path / "short.toml"
    sc.save(path)
    out = tmp_path / "out"
    children: list[int] = []
    code, text, took = _interrupt(["experiment", str(path), "--runs", "400", "--workers", "2"], out,
                                  "on the arm", typed=True, children=children)
    assert code == 130, text[-3000:]
    assert "interrupted" in text and "Traceback" not in text and "KeyboardInterrupt" not in text, text[-3000:]
    assert took < 10.0, took
    assert not out.exists() or not any(out.iterdir())
    assert len(children) >= 2, children    # the two workers were running
    time.sleep(1.0)

    def running(pid: int) -> bool:   # exists and is not a zombie
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split(") ")[-1][:1] not in "ZX"
        except FileNotFoundError:
            return False

    assert not [pid for pid in children if running(pid)], children
