"""Progress bars (issue 25): a long computation shows done/total and the time left, from the
engine's own count of its runs (a StopToken's progress) or from a counted Python loop."""

from __future__ import annotations

import io
import re
import threading
import time

import numpy as np
import pytest

import vsplan
from vsplan import api


def test_the_tail_says_done_total_and_time_left():
    assert api.Progress.tail(None, None, 3.0).strip() == "3.0 s"
    assert api.Progress.tail(0, 100, 1.0).endswith("? left")
    # 25 of 100 in 10 s: 30 s left at that rate.
    t = api.Progress.tail(25, 100, 10.0)
    assert t.startswith("25/100") and " 25.0 %" in t and t.endswith("30 s left"), t
    assert api.Progress.tail(1, 1000, 1.0).endswith("16 min 39 s left")
    assert api.Progress.tail(1, 10**5, 1.0).endswith("27 h 46 min left")
    assert api.Progress.tail(100, 100, 7.0).endswith("0 s left")


def test_a_monte_carlo_counts_its_runs_on_the_token():
    sc = vsplan.scenario.load_default()
    model, box = sc.model(), sc.box()
    plan = vsplan.plan(model, sc.q_start, box, candidates=1, seed=1, alpha=sc.alpha, beta=sc.beta, check_runs=0)
    stop = vsplan.StopToken()
    assert stop.progress == (0, 0)
    seen = []
    done = threading.Event()

    def watch():
        while not done.is_set():
            seen.append(stop.progress)
            time.sleep(0.005)

    th = threading.Thread(target=watch)
    th.start()
    try:
        vsplan.simulate(model, plan.best_trajectory, box, 20000, seed=3, stop=stop, settings=sc.tracker_settings())
    finally:
        done.set()
        th.join()
    assert stop.progress == (20000, 20000)
    counts = [d for d, t in seen if t == 20000]
    assert counts == sorted(counts)                 # it only goes forward
    assert any(0 < d < 20000 for d in counts), seen[-5:]   # and was seen part way


def test_a_bar_draws_the_count(monkeypatch):
    out = io.StringIO()
    p = api.Progress(bars=True, stream=out)

    def slow(progress=None):
        for k in range(5):
            progress(k, 5)
            time.sleep(0.15)
        progress(5, 5)
        return 7

    assert p.task("counting", slow, counted=True) == 7
    text = out.getvalue()
    assert re.search(r"\d/5 +\d+\.\d % +\d+\.\d s, +\S+ s left", text), text
    assert "done" in text.splitlines()[-1]
    out = io.StringIO()
    list(api.Progress(bars=True, stream=out).each("items", range(4)))
    assert "3/4" in out.getvalue()
