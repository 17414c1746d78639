"""Draw a report's figures side by side. Each figure is one call, a function and its arguments,
that returns PNG bytes; the calls are independent, so they are shared between this process and
forked copies of it, one per further CPU, each taking the next call not yet taken.

The copies only draw: the arguments are arrays already read, and a copy never touches an
artifact, the run folder's lock or the report files. A figure a copy could not deliver (it
raised, or died) is drawn again here, so that its error is raised here as in a serial run. The
bytes do not depend on which process drew them.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterator

Call = tuple[Callable[..., bytes], tuple]


def cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def render(calls: dict[str, Call], order: list[str] | None = None, workers: int | None = None) -> dict[str, bytes]:
    """Every call's bytes, by name, in the order of ``calls`` (see ``Drawing``)."""
    with Drawing(calls, order, workers) as drawing:
        return drawing.result()


class Drawing:
    """Calls being drawn: forked copies of this process start on them at once, and ``result``
    has this process draw what is left and returns every call's bytes, by name, in the order of
    ``calls``. In between, this process is free for other work. Use as a context manager: on the
    way out the copies are ended, if an error left them running.

    Parameters
    ----------
    calls : dict of name -> (function, arguments)
    order : list of names, optional
        The order in which the calls are taken; the slowest first keeps the processes evenly busy.
        Default: the order of ``calls``.
    workers : int, optional
        Processes drawing, this one included. Default: one per CPU, at most one per call; 1 draws
        everything here, in ``result``. Without ``fork`` (Windows) everything is drawn here.
    """

    def __init__(self, calls: dict[str, Call], order: list[str] | None = None, workers: int | None = None):
        self.calls = calls
        self.order = list(calls) if order is None else list(order)
        assert sorted(self.order) == sorted(calls), "order must name every call once"
        workers = min(cpus() if workers is None else workers, len(calls))
        self.children: list = []
        self.taken = None
        if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.current_process().daemon:
            return  # (a daemonic process may not have children)
        ctx = multiprocessing.get_context("fork")
        self.taken = ctx.Value("i", 0)  # index in ``order`` of the next call not yet taken
        parent = os.getpid()
        for stream in (sys.stdout, sys.stderr):  # a copy must not write out what this process had buffered
            if stream is not None:
                stream.flush()
        try:
            for _ in range(workers - 1):
                receive, send = ctx.Pipe(duplex=False)
                child = ctx.Process(target=_child, args=(calls, self.order, self.taken, send, parent), daemon=True)
                try:
                    child.start()
                except OSError:  # no more processes to be had: this one draws what the others do not
                    receive.close()
                    send.close()
                    break
                send.close()
                self.children.append((child, receive))
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> Drawing:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def result(self) -> dict[str, bytes]:
        results: dict[str, bytes] = {}
        if self.taken is not None:
            results.update(_take(self.calls, self.order, self.taken))
            for child, receive in self.children:
                try:
                    results.update(receive.recv())
                except (EOFError, OSError):  # the copy died: what it took is drawn below
                    pass
                child.join()
        for name in self.calls:
            if name not in results:
                results[name] = _call(self.calls[name])
        return {name: results[name] for name in self.calls}

    def close(self) -> None:
        """End the copies still running."""
        for child, receive in self.children:
            if child.is_alive():
                child.terminate()
            child.join()
            receive.close()
        self.children = []


def _call(call: Call) -> bytes:
    function, args = call
    return function(*args)


def _take(calls: dict[str, Call], order: list[str], taken) -> Iterator[tuple[str, bytes]]:
    """Draw the next call not yet taken by any process, until none is left."""
    while True:
        with taken.get_lock():
            index = taken.value
            taken.value = index + 1
        if index >= len(order):
            return
        name = order[index]
        yield name, _call(calls[name])


def _child(calls: dict[str, Call], order: list[str], taken, send, parent: int) -> None:
    """A forked copy: draw calls until none is left, then send their bytes in one message. Ctrl-C
    is the parent's to handle (it ends the copies); the copy dies with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with(parent)
    done: dict[str, bytes] = {}
    try:
        for name, data in _take(calls, order, taken):
            done[name] = data
    except Exception:  # noqa: BLE001 - the parent draws this call again and raises its error
        pass
    try:
        send.send(done)
        send.close()
    except OSError:  # the parent stopped listening: it has ended, or is ending, this copy
        pass


def _die_with(parent: int) -> None:
    """On Linux, have the kernel kill this process when its parent dies."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
