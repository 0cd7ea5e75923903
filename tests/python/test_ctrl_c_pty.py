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


def _interrupt(args: list[str], out, wait_for: str) -> tuple[int, str, float]:
    master, slave = os.openpty()
    env = dict(os.environ, PYTHONUNBUFFERED="1", TERM="xterm")
    proc = subprocess.Popen([sys.executable, "-m", "vsplan", *args, "--output", str(out)], stdin=slave,
                            stdout=slave, stderr=slave, env=env, close_fds=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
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
        t0 = time.monotonic()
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
