"""A sweep's cluster (issue 26): the local one reachable only with its own credentials and serving
no HTTP; an existing one (--scheduler) checked before it is reached and refused when it does not
answer in time."""

from __future__ import annotations

import socket
import ssl
import threading
import warnings

import psutil
import pytest

from pipeline.experiments import sweep_cluster
from tests.conftest import lamic, tree_hashes

DASHBOARD_PORT = 8787  # Dask's default for the scheduler's HTTP server (Scheduler's default_port)


@pytest.fixture
def dashboard_port_busy():
    """Port 8787 held on 127.0.0.1 for the test, as another Dask cluster on the machine would hold it
    (if something holds it already, it is busy as it is)."""
    with socket.socket() as held:
        try:
            held.bind(("127.0.0.1", DASHBOARD_PORT))
            held.listen(1)
        except OSError:
            pass
        yield


def listening_ports() -> set[int]:
    """The TCP ports this process and its children listen on."""
    me = psutil.Process()
    ports = set()
    for proc in [me, *me.children(recursive=True)]:
        try:
            ports |= {c.laddr.port for c in proc.net_connections("tcp") if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return ports


def port_of(address: str) -> int:
    return int(address.rsplit(":", 1)[1])


def refused_without_credentials(address: str) -> list[str]:
    """How each of two strangers fares at ``address``: a plain tcp:// connection, and a tls://
    one with credentials of its own (another user's Security.temporary()). 'refused' or what
    it got."""
    import asyncio

    from distributed import Security
    from distributed.comm import connect

    async def attempt(url, args):
        comm = await connect(url, timeout=5, **args)
        try:
            await comm.write({"op": "identity"})
            return f"answered {await comm.read()!r}"
        finally:
            comm.abort()

    host_port = address.split("://", 1)[1]
    stranger = Security.temporary().get_connection_args("client")
    out = []
    for url, args in ((f"tcp://{host_port}", {}), (f"tls://{host_port}", stranger)):
        try:
            out.append(asyncio.run(asyncio.wait_for(attempt(url, args), 10)))
        except Exception:  # noqa: BLE001 - closed, reset, handshake refused, or no answer: refused
            out.append("refused")
    return [*out, tls_without_a_certificate(host_port)]


def tls_without_a_certificate(host_port: str) -> str:
    """A TLS client that shows no certificate and checks none of the server's: 'refused' only if the
    server itself refuses it (TLS 1.3 sends the refusal of a missing client certificate as an alert
    after the handshake, which the first read meets); 'accepted' if it is let in and waited on."""
    host, port = host_port.rsplit(":", 1)
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    context.check_hostname, context.verify_mode = False, ssl.CERT_NONE
    try:
        with socket.create_connection((host, int(port)), timeout=5) as raw, context.wrap_socket(raw) as tls:
            data = tls.recv(1)  # sends nothing: a server that let it in waits for a message, and the read times out
            return f"answered {data!r}" if data else "refused"
    except (ssl.SSLError, ConnectionResetError, BrokenPipeError):
        return "refused"
    except TimeoutError:
        return "accepted"


def test_the_local_cluster_refuses_whoever_lacks_its_credentials_and_serves_no_http(dashboard_port_busy):
    before = listening_ports()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cluster = sweep_cluster.local_cluster(1)
    try:
        client = sweep_cluster.connect(cluster)
        try:
            assert [str(w.message) for w in caught] == []  # nothing about 8787, which is busy
            assert client.submit(sum, [1, 2]).result() == 3  # its owner gets through
            scheduler = cluster.scheduler_address
            workers = list(cluster.scheduler.workers)
            nannies = [ws.nanny for ws in cluster.scheduler.workers.values()]
            assert scheduler.startswith("tls://") and workers and all(a.startswith("tls://") for a in [*workers, *nannies])
            for address in (scheduler, *workers, *nannies):
                assert refused_without_credentials(address) == ["refused"] * 3, address
            # no port but the cluster's own TLS ones: neither the scheduler's HTTP server nor the workers'
            assert listening_ports() - before == {port_of(a) for a in (scheduler, *workers, *nannies)}
        finally:
            client.close()
    finally:
        cluster.close()


# --------------------------------------------------------------------------------------------
# --scheduler

SWEEP = ["sweep", "--config", "configs/toy.yaml", "--grid", "demos.bump=0.03,0.06", "--until", "demos", "--name", "s"]


@pytest.mark.parametrize("address", ["garbage", "http://x", "tcp://[::1", "", "tcp://host", "tcp://:8786",
                                     "tcp://127.0.0.1:0", "tcp://127.0.0.1:99999", "tcp://a:1/path", "ucx://127.0.0.1:8786"])
def test_a_malformed_scheduler_address_is_one_line_before_any_connection(workdir, no_cluster, address):
    result = lamic(*SWEEP, "--scheduler", address)
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert result.stderr.strip().splitlines() == [
        f"lamic: error: --scheduler {address!r}: expected tcp://HOST:PORT or tls://HOST:PORT, e.g. tls://10.0.0.5:8786"]
    assert tree_hashes(workdir) == {}


def test_a_tls_scheduler_without_the_users_certificates_is_one_line(workdir, no_cluster, monkeypatch):
    import dask

    with dask.config.set({key: None for key in sweep_cluster.TLS_KEYS}):  # dask read its environment long ago
        result = lamic(*SWEEP, "--scheduler", "tls://127.0.0.1:8786")
    assert result.exit_code == 2
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("lamic: error: --scheduler tls://127.0.0.1:8786: a tls:// scheduler needs your certificates: "
                           "set DASK_DISTRIBUTED__COMM__TLS__CA_FILE"), line


@pytest.fixture
def silent_server():
    """A TCP server on 127.0.0.1 that accepts every connection and never says anything."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted = []

    def accept():
        while True:
            try:
                accepted.append(server.accept()[0])
            except OSError:  # closed at the end of the test
                return

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    server.close()
    for conn in accepted:
        conn.close()


def test_a_scheduler_that_accepts_and_says_nothing_is_refused_after_the_stated_timeout(workdir, silent_server, monkeypatch):
    monkeypatch.setattr(sweep_cluster, "CONNECT_TIMEOUT", 1.0)  # the shipped 10 s, shortened for the test
    address = f"tcp://127.0.0.1:{silent_server}"
    result = lamic(*SWEEP, "--scheduler", address, "--quiet")
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert result.stderr.strip().splitlines() == [f"lamic: error: --scheduler {address}: no answer within 1 s; is it a Dask scheduler?"]
    assert tree_hashes(workdir) == {}
