"""The Dask cluster a sweep runs on (issue 26): reachable by its owner only, answering in bounded
time, and shut down whole on Ctrl-C.

* The LocalCluster (``local_cluster``) speaks TLS with credentials made for it alone
  (distributed's ``Security.temporary()``: a self-signed key and certificate, kept in memory and
  handed to the worker processes it spawns). Every connection to its scheduler, nannies and
  workers must present that certificate, so another user of the machine, who can reach
  127.0.0.1 but not this process's memory, is refused at the TLS handshake. It serves no HTTP:
  the scheduler's and the workers' HTTP servers (which distributed starts even without a
  dashboard) are stopped as soon as they are up.
* An existing cluster (``--scheduler``) is checked before any connection (``checked_address``):
  tcp:// or tls://, a host and a port. A tls:// scheduler is reached with the user's own
  certificates, read from dask's configuration (``distributed.comm.tls.ca-file``,
  ``distributed.comm.tls.client.cert`` and ``.key``, or the DASK_DISTRIBUTED__COMM__TLS__*
  environment variables). A scheduler that does not answer within CONNECT_TIMEOUT seconds is
  refused (distributed's own client waits for ever on a server that accepts and says nothing).
* On Ctrl-C (``stop_now``) the local workers are killed rather than asked to finish their tasks,
  and the temp files of the writes they were making are removed. The workers never see the
  Ctrl-C themselves: the terminal sends SIGINT to the whole foreground process group, so the
  worker processes are started with SIGINT ignored (a disposition a child process inherits), and
  only the lamic process handles it.
"""

from __future__ import annotations

import asyncio
import logging
import os
import signal
import shutil
import threading
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import urlsplit

from distributed import WorkerPlugin

from pipeline.errors import LamicError

CONNECT_TIMEOUT = 10.0  # seconds an existing scheduler has to answer lamic's first message
SCHEMES = ("tcp", "tls")
ADDRESS_HELP = "expected tcp://HOST:PORT or tls://HOST:PORT, e.g. tls://10.0.0.5:8786"
TLS_KEYS = {  # dask config key -> its environment variable
    "distributed.comm.tls.ca-file": "DASK_DISTRIBUTED__COMM__TLS__CA_FILE",
    "distributed.comm.tls.client.cert": "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT",
    "distributed.comm.tls.client.key": "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY",
}


# --------------------------------------------------------------------------------------------
# The local cluster


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded worker processes on 127.0.0.1, over TLS with
    temporary credentials, serving no HTTP; ``cluster.security`` holds the credentials.

    The scheduler's HTTP server is given no routes and an OS-chosen loopback port while it starts
    (LocalCluster's dashboard_address=None keeps only the Bokeh dashboard off: the server would
    otherwise take port 8787, warn on the user's stderr where another cluster holds it, and serve
    info pages and metrics), then stopped; so are the workers' (``_NoHttp``). The worker processes
    start with SIGINT ignored (``_sigint_ignored``; a signal mask would not do: Python's
    subprocesses start with an empty one), so a Ctrl-C in the second the cluster takes to start
    is ignored too; once it is up, Ctrl-C stops the sweep (``stop_now``).
    """
    import dask
    from dask.distributed import LocalCluster, Security

    security = Security.temporary()
    routes = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    cluster = None
    try:
        with dask.config.set(routes):
            with _sigint_ignored():
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       protocol="tls://", security=security, dashboard_address=None,
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
        cluster.sync(_stop_http, cluster.scheduler)
    except BaseException:
        if cluster is not None:
            stop_now(None, cluster, {}, [])
        raise
    return cluster


@contextmanager
def _sigint_ignored():
    """SIGINT ignored by this process, and so by every process it starts meanwhile (they inherit
    the disposition, and Python keeps an ignored SIGINT ignored); only from the main thread,
    where Python lets a program set a signal's handler."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


async def _stop_http(server) -> None:
    """Stop a scheduler's or worker's HTTP server (on its event loop, where tornado wants it)."""
    http = getattr(server, "http_server", None)
    if http is not None:
        http.stop()


class _NoHttp(WorkerPlugin):
    """A worker plugin (registered by ``connect`` on the local cluster): each worker, and any
    worker its nanny restarts, stops its HTTP server and ignores SIGINT."""

    name = "lamic-no-http"
    idempotent = True

    def setup(self, worker) -> None:
        http = getattr(worker, "http_server", None)
        if http is not None:
            http.stop()
        if threading.current_thread() is threading.main_thread():  # where the worker runs its event loop
            signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------------------------
# An existing cluster


def checked_address(address: str) -> str:
    """``--scheduler``'s address, if it is one: tcp:// or tls://, a host, a port from 1 to 65535,
    nothing else. Checked before anything connects; refused as one line."""
    text = address.strip()
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:  # 'tcp://[::1', a port that is no number
        raise LamicError(f"--scheduler {address!r}: {ADDRESS_HELP}") from None
    if parts.scheme not in SCHEMES or not parts.hostname or port is None or not 0 < port < 65536 \
            or parts.path or parts.query or parts.fragment or parts.username is not None:
        raise LamicError(f"--scheduler {address!r}: {ADDRESS_HELP}")
    return text


def security_for(address: str):
    """The credentials to reach ``address``: none for tcp://; for tls://, the user's certificates
    from dask's configuration, refused as one line if they are not all given."""
    import dask
    from dask.distributed import Security

    if not address.startswith("tls://"):
        return None
    missing = [env for key, env in TLS_KEYS.items() if not dask.config.get(key, None)]
    if missing:
        raise LamicError(f"--scheduler {address}: a tls:// scheduler needs your certificates: set {', '.join(missing)} "
                         "(or distributed.comm.tls.ca-file, client.cert and client.key in dask's config)")
    for key, env in TLS_KEYS.items():
        if not Path(dask.config.get(key)).is_file():
            raise LamicError(f"{dask.config.get(key)}: no such file ({env})")
    return Security(require_encryption=True)


def connect(cluster=None, scheduler: str | None = None):
    """A Client of the local ``cluster`` (with its worker plugin), or of the scheduler at
    ``scheduler`` once it has answered within CONNECT_TIMEOUT seconds."""
    from dask.distributed import Client

    if cluster is not None:
        client = Client(cluster, security=cluster.security, timeout="30s")
        client.register_plugin(_NoHttp())
        return client
    address = checked_address(scheduler)
    security = security_for(address)
    _answers(address, security)
    return Client(address, security=security, timeout=f"{CONNECT_TIMEOUT}s")


def _answers(address: str, security) -> None:
    """Refuse a scheduler that does not answer an identity request within CONNECT_TIMEOUT."""
    from distributed.comm import connect as comm_connect

    args = security.get_connection_args("client") if security is not None else {}

    async def identity():
        comm = await comm_connect(address, timeout=CONNECT_TIMEOUT, **args)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    try:
        asyncio.run(asyncio.wait_for(identity(), CONNECT_TIMEOUT))
    except (asyncio.TimeoutError, TimeoutError):
        raise LamicError(f"--scheduler {address}: no answer within {CONNECT_TIMEOUT:g} s; is it a Dask scheduler?") from None
    except Exception as err:  # noqa: BLE001 - refused, reset, a TLS handshake that fails: no scheduler to use
        raise LamicError(f"--scheduler {address}: cannot connect ({type(err).__name__}: {' '.join(str(err).split())[:200]})") from None


# --------------------------------------------------------------------------------------------
# Ctrl-C


def stop_now(client, cluster, futures, folders: list[Path]) -> None:
    """After a Ctrl-C (or any failure with a cluster up; ``client`` and ``cluster`` may be None):
    kill the local cluster's workers where they stand, forget the tasks, close
    the cluster, and remove the temp files (``*.tmp-<pid>``, the stage cache's ``tmp-<pid>-*``)
    of the writes the killed workers were making, under ``folders``. distributed's logging is
    silenced meanwhile (a cluster closed under its running tasks warns of every one of them), and
    a second Ctrl-C is ignored until the cluster is down: the command is ending already."""
    from pipeline.store import TMP_MARK

    logging.disable(logging.CRITICAL)
    try:
        with _sigint_ignored():
            nannies = [] if cluster is None else list(cluster.workers.values())
            for nanny in nannies:
                nanny.close_gracefully(reason="lamic-interrupted")  # distributed's sign not to restart the worker
            pids = [nanny.pid for nanny in nannies if nanny.pid]
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            if client is not None:
                client.cancel(list(futures), force=True)
                client.close(timeout=CONNECT_TIMEOUT)
            if cluster is not None:
                cluster.close(timeout=CONNECT_TIMEOUT)
            # a half-written file (<name>.tmp-<pid>), a replaced one kept for a rollback (<name>.tmp-old-<pid>),
            # the stage cache's temp folders (tmp-<pid>-*)
            _remove_temp_files(folders, [f"{TMP_MARK}{mark}{pid}" for pid in pids for mark in ("", "old-")],
                               [f"tmp-{pid}-" for pid in pids])
    finally:
        logging.disable(logging.NOTSET)


def _remove_temp_files(folders: list[Path], endings: list[str], prefixes: list[str]) -> None:
    """Remove every file under ``folders`` whose name ends with one of ``endings`` and every
    folder whose name starts with one of ``prefixes`` (never following a symlink)."""
    if not endings:
        return
    for folder in folders:
        for top, dirs, files in os.walk(folder):
            for name in files:
                if name.endswith(tuple(endings)):
                    Path(top, name).unlink(missing_ok=True)
            for name in list(dirs):
                if name.startswith(tuple(prefixes)):
                    shutil.rmtree(Path(top, name), ignore_errors=True)
                    dirs.remove(name)
