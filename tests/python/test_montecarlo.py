"""Long Monte Carlos: only what is asked for is kept (the summary is over every run, the
same bits whatever is kept and whatever the thread count), and Ctrl-C or a StopToken stops
one within about a second, leaving no output folder behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import vsplan


@pytest.fixture(scope="module")
def pbvs_scene():
    sc = vsplan.scenario.load_default()
    return sc, sc.model(), vsplan.ToleranceBox(sc.box_center, sc.box_half_width)


def test_kept_runs_and_traces_do_not_change_the_summary(pbvs_scene):
    sc, model, box = pbvs_scene
    kw = dict(seed=5, steps=40, P0=sc.P0)
    full = vsplan.simulate_pbvs(model, sc.q_start, box, 300, keep_traces=True, threads=2, **kw)
    part = vsplan.simulate_pbvs(model, sc.q_start, box, 300, keep_traces=7, keep_runs=11, threads=1, **kw)
    none = vsplan.simulate_pbvs(model, sc.q_start, box, 300, keep_runs=False, threads=2, **kw)
    assert full.kept_runs == 300 and full.traced_runs == 300
    assert part.kept_runs == 11 and part.traced_runs == 7 and none.kept_runs == 0 and none.traces is None
    assert part.final_positions.shape == (11, 3) and part.traces.shape == (7, 41, 3)
    assert none.final_positions.shape == (0, 3) and none.success.shape == (0,)
    np.testing.assert_array_equal(part.final_positions, full.final_positions[:11])
    np.testing.assert_array_equal(part.traces, full.traces[:7])
    np.testing.assert_array_equal(part.steps_run, full.steps_run[:11])
    for sim in (part, none):
        assert sim.runs == 300 and sim.successes == full.successes and sim.diverged == full.diverged
        assert sim.success_rate == full.success_rate and sim.confidence_interval == full.confidence_interval
        np.testing.assert_array_equal(sim.final_mean, full.final_mean)
        np.testing.assert_array_equal(sim.final_cov, full.final_cov)
    ok = ~full.diverged_runs
    np.testing.assert_allclose(full.final_mean, full.final_positions[ok].mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(full.final_cov, np.cov(full.final_positions[ok].T), rtol=1e-9, atol=1e-18)
    assert full.successes == int(full.success.sum())


def test_the_lqg_monte_carlo_keeps_what_is_asked_too(scene):
    sc, model, q = scene
    box = vsplan.ToleranceBox(sc.box_center, sc.box_half_width)
    full = vsplan.simulate(model, q, box, 500, seed=3, beta=sc.beta, keep_traces=True, threads=1)
    part = vsplan.simulate(model, q, box, 500, seed=3, beta=sc.beta, keep_traces=4, keep_runs=9, threads=2)
    assert part.final_positions.shape == (9, 3) and part.traces.shape == (4, q.shape[0], 3)
    np.testing.assert_array_equal(part.final_positions, full.final_positions[:9])
    np.testing.assert_array_equal(part.traces, full.traces[:4])
    assert part.successes == full.successes == int(full.success.sum())
    np.testing.assert_array_equal(part.final_mean, full.final_mean)
    np.testing.assert_array_equal(part.final_cov, full.final_cov)
    token = vsplan._core.StopToken()
    token.request()
    with pytest.raises(KeyboardInterrupt):
        vsplan.simulate(model, q, box, 10**6, stop=token)


def test_bad_output_counts(pbvs_scene):
    sc, model, box = pbvs_scene
    for bad in (-1, 1.5, "all", None):
        with pytest.raises(ValueError, match="keep_runs"):
            vsplan.simulate_pbvs(model, sc.q_start, box, 2, keep_runs=bad)
        with pytest.raises(ValueError, match="keep_traces"):
            vsplan.simulate_pbvs(model, sc.q_start, box, 2, keep_traces=bad)
    with pytest.raises(ValueError, match="runs"):
        vsplan.simulate_pbvs(model, sc.q_start, box, vsplan._core.MAX_MONTE_CARLO_RUNS + 1)
    with pytest.raises(ValueError, match="stop"):
        vsplan.simulate_pbvs(model, sc.q_start, box, 2, stop="now")


def test_a_stop_request_ends_a_long_run_within_a_second(pbvs_scene):
    sc, model, box = pbvs_scene
    token = vsplan._core.StopToken()
    timer = threading.Timer(0.5, token.request)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        vsplan.simulate_pbvs(model, sc.q_start, box, 10**7, keep_runs=0, stop=token, P0=sc.P0)
    late = time.perf_counter() - t0 - 0.5
    timer.join()
    assert token.requested and late < 1.0, late
    # The token can be withdrawn and the engine runs normally again.
    token.clear()
    assert vsplan.simulate_pbvs(model, sc.q_start, box, 3, stop=token, steps=5).runs == 3


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process")
def test_ctrl_c_on_the_command_line_returns_at_once_and_leaves_no_folder(tmp_path):
    out = tmp_path / "pbvs-out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # Ctrl-C at a terminal always reaches the command: give the child the default SIGINT action
    # even when this suite runs where SIGINT is ignored (a background job of a non-interactive
    # shell passes SIG_IGN down to its children, and Python then installs no handler).
    proc = subprocess.Popen([sys.executable, "-m", "vsplan", "pbvs", "--runs", "10000000", "--output", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert out.exists(), proc.communicate()
        time.sleep(1.0)          # into the Monte Carlo
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()   # and close its pipes
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert took < 3.0, took       # about a second on a loaded machine; the engine stops between runs
    assert not out.exists()       # nothing half-written blocks a rerun
