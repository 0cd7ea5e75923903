"""Maps that cannot exceed their bounds (issue 26): grid sizes computed with exact integers before
anything is allocated (counts 1e9 per axis, step 1e-6 mm), a hard limit even with force, memory
per target a few numbers (not a trajectory), progress reported, a stop token that stops; the
scheduler address checked at once and a foreign service refused within the timeout."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

import vsplan
from vsplan import mapping, scenario
from vsplan.cli import main

MAP = (scenario.default_path().parent / "map_paper.toml").read_text()


def _scenario(tmp_path, grid: str):
    text = MAP.replace("counts = [6, 6, 3]", grid)
    path = tmp_path / "m.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("grid,match", [
    ("counts = [1e9, 1e9, 1e9]", r"m.toml:\d+: map.counts: the grid has 1000000000000000000000000000 targets"),
    ("counts = [1000000, 1000000, 3]", r"map.counts: the grid has 3000000000000 targets"),
    ("step_mm = [1e-6, 1e-6, 1e-6]", r"map.step_mm: step 1e-06 mm over 500 mm on axis x gives more than 1000000"),
    ("step_mm = [0.5, 0.5, 0.5]", r"map.step_mm: the grid has \d+ targets .* more than the 1000000"),
])
def test_huge_grids_are_refused_before_allocation_even_with_force(tmp_path, grid, match, capsys):
    path = _scenario(tmp_path, grid)
    sc = scenario.load(path)
    t0 = time.perf_counter()
    for force in (False, True):
        with pytest.raises(scenario.ScenarioError, match=match):
            mapping.grid_targets(sc, force=force)
    assert main(["map", str(path), "--force", "-o", str(tmp_path / "out")]) == 2
    assert "more than" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "out").exists()


def test_max_targets_still_applies_without_force(tmp_path):
    sc = scenario.load(_scenario(tmp_path, "counts = [30, 30, 30]"))
    with pytest.raises(scenario.ScenarioError, match=r"27000 targets \(30 x 30 x 30\), more than map.max_targets = 10000"):
        mapping.grid_targets(sc)
    assert mapping.grid_targets(sc, force=True).targets.shape == (27000, 4, 4)


@pytest.fixture(scope="module")
def small():
    sc = scenario.load_default()
    T = np.repeat(np.asarray(sc.target)[None], 6, axis=0)
    T[:, 0, 3] += np.linspace(-0.02, 0.02, 6)
    T[-1, 0, 3] = 5.0     # out of reach
    return sc, sc.model(), sc.box(), T


def test_only_numbers_are_kept_per_target_and_progress_is_reported(small):
    sc, model, box, T = small
    seen = []
    pm = vsplan.probability_map(model, sc.q_start, box, T, candidates=1, seed=3, threads=2,
                                progress=lambda done, total: seen.append((done, total)))
    assert [t is not None for t in pm.trajectories] == [k == pm.best for k in range(len(T))]
    assert pm.reachable.tolist() == [True] * 5 + [False]
    assert seen[-1] == (6, 6) and all(t == 6 for _, t in seen)
    full = vsplan.probability_map(model, sc.q_start, box, T, candidates=1, seed=3, threads=2, keep_trajectories=True)
    assert sum(t is not None for t in full.trajectories) == 5
    np.testing.assert_array_equal(full.probabilities, pm.probabilities)
    np.testing.assert_array_equal(full.trajectories[pm.best], pm.best_trajectory)


def test_a_stop_token_stops_the_map_without_running_queued_targets(small, monkeypatch):
    sc, model, box, T = small
    many = np.repeat(T[:1], 400, axis=0)
    stop = vsplan.StopToken()
    planned = [0]
    at_request = []
    original = mapping._plan_target

    def counted(*args, **kwargs):
        planned[0] += 1
        return original(*args, **kwargs)

    def progress(done, total):
        if done >= 2 and not stop.requested:
            at_request.append((planned[0], time.perf_counter()))
            stop.request()

    monkeypatch.setattr(mapping, "_plan_target", counted)
    with pytest.raises(KeyboardInterrupt):
        vsplan.probability_map(model, sc.q_start, box, many, candidates=1, seed=3, threads=2, progress=progress,
                               stop=stop)
    started, t = at_request[0]
    assert time.perf_counter() - t < 1.5
    assert planned[0] - started <= 4          # the 2 x threads in flight at most, none of the queue
    assert planned[0] < 400


# ---------------------------------------------------------------- the scheduler address

@pytest.mark.parametrize("address,match", [
    ("tcp://", r"expected an address like tcp://host:8786"),
    ("tcp://host", r"expected an address like tcp://host:8786"),
    ("tcp://host:99999", r"expected a port number from 1 to 65535, got '99999'"),
    ("http://host:8786", r"the scheme 'http'"),
    ("tcp://a b:1", r"expected an address like"),
])
def test_a_malformed_scheduler_address_fails_at_once(small, address, match, capsys, tmp_path):
    sc, model, box, T = small
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=match):
        vsplan.probability_map(model, sc.q_start, box, T[:1], scheduler=address)
    assert time.monotonic() - t0 < 1.0
    assert main(["map", "map_paper", "--scheduler", address, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def _server(reply: bytes | None):
    """A TCP service on localhost that greets with `reply` (None: says nothing)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    stop = threading.Event()

    def serve():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            if reply:
                conn.sendall(reply)
            time.sleep(0.5)
            conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    return srv.getsockname()[1], stop, srv


@pytest.mark.parametrize("reply,match", [
    (b"SSH-2.0-OpenSSH_9.2p1 Debian\r\n", r"is not a Dask scheduler \(it answered 'SSH-2.0-'"),
    (None, r"accepts connections but does not answer as a Dask scheduler within 1 s"),
])
def test_a_foreign_service_is_refused_within_the_timeout(small, reply, match, capsys, tmp_path):
    pytest.importorskip("distributed")
    sc, model, box, T = small
    port, stop, srv = _server(reply)
    try:
        t0 = time.monotonic()
        with pytest.raises(ValueError, match=match):
            vsplan.probability_map(model, sc.q_start, box, T[:1], scheduler=f"tcp://127.0.0.1:{port}",
                                   connect_timeout=1.0)
        assert time.monotonic() - t0 < 3.0
        assert main(["map", "map_paper", "--scheduler", f"127.0.0.1:{port}", "-o", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "not" in err
    finally:
        stop.set()
        srv.close()


@pytest.mark.parametrize("scheme", ["ws", "tcp"])
def test_a_web_server_is_not_a_websocket_scheduler(small, scheme, capsys, tmp_path):
    # An HTTP server answers the websocket upgrade with a page: refused at once, one line; the
    # same server at tcp:// is refused by the handshake check. Nothing listening: refused too.
    pytest.importorskip("distributed")
    sc, model, box, T = small
    port, stop, srv = _server(b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\n\r\n")
    try:
        t0 = time.monotonic()
        with pytest.raises(ValueError, match=r"is not a Dask scheduler"):
            vsplan.probability_map(model, sc.q_start, box, T[:1], scheduler=f"{scheme}://127.0.0.1:{port}",
                                   connect_timeout=1.0)
        assert time.monotonic() - t0 < 3.0
    finally:
        stop.set()
        srv.close()
    assert main(["map", "map_paper", "--scheduler", f"ws://127.0.0.1:{port}", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "cannot connect" in err


def test_a_websocket_scheduler_is_accepted(small):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, protocol="ws://", dashboard_address=None) as cluster:
        client, opened, address = mapping._connect(cluster.scheduler_address, 5.0)
        try:
            assert opened and address == cluster.scheduler_address
        finally:
            client.close()


def test_tls_without_credentials_is_refused_at_once(small, capsys, tmp_path):
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    for scheme in ("tls", "wss"):
        assert main(["map", "map_paper", "--scheduler", f"{scheme}://127.0.0.1:9", "-o", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "needs TLS credentials" in err, err
    assert time.monotonic() - t0 < 3.0


def test_a_foreign_tls_service_is_refused_and_a_tls_scheduler_accepted(small, tmp_path):
    # With credentials in Dask's configuration: a TLS server that is not Dask (it completes the
    # handshake, then sends an HTTP reply) is refused by the frame check within the timeout; a
    # Dask scheduler behind TLS with the same credentials is accepted.
    import shutil
    import ssl
    import subprocess

    distributed = pytest.importorskip("distributed")
    import dask

    if shutil.which("openssl") is None:
        pytest.skip("needs the openssl command to make a test certificate")
    key, cert = tmp_path / "key.pem", tmp_path / "cert.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(cert),
                    "-days", "1", "-subj", "/CN=localhost", "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"],
                   check=True, capture_output=True)
    config = {"distributed.comm.tls.ca-file": str(cert), "distributed.comm.tls.client.cert": str(cert),
              "distributed.comm.tls.client.key": str(key), "distributed.comm.require-encryption": False}
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(str(cert), str(key))
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(2)
    port = srv.getsockname()[1]

    def serve():
        try:
            conn, _ = srv.accept()
            with ctx.wrap_socket(conn, server_side=True) as tls:
                tls.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
                time.sleep(0.5)
        except OSError:
            pass

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    with dask.config.set(config):
        try:
            t0 = time.monotonic()
            with pytest.raises(ValueError, match=r"is not a Dask scheduler \(it answered 'HTTP/1.1'"):
                mapping._connect(f"tls://127.0.0.1:{port}", 2.0)
            assert time.monotonic() - t0 < 3.0
        finally:
            srv.close()
        security = distributed.Security(tls_ca_file=str(cert), tls_scheduler_cert=str(cert), tls_scheduler_key=str(key),
                                        tls_client_cert=str(cert), tls_client_key=str(key), require_encryption=True)
        with distributed.LocalCluster(n_workers=0, protocol="tls://", host="127.0.0.1", security=security,
                                      dashboard_address=None) as cluster:
            client, opened, address = mapping._connect(cluster.scheduler_address, 5.0)
            try:
                assert opened and address.startswith("tls://")
            finally:
                client.close()
