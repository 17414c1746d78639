"""`lamic gc` takes the per-key locks the workers hold (issue 26, item 4): it never removes an entry
between a worker's lookup and its read. Deterministic: the test holds a key's lock itself, as a
worker does (flock conflicts between two open file descriptions, so gc's own open of the lock
file meets it exactly as another process's would), and no timing decides anything."""

from __future__ import annotations

import shutil

import pytest

from pipeline.experiments import cache
from tests.conftest import lamic
from tests.test_house_export import everything

TOY = ["-c", "configs/toy.yaml", "--set", "report.setups=[]"]


@pytest.fixture
def unused(workdir):
    """One cache entry, the toy's demos, that no run holds any more: (root, its key)."""
    assert lamic("demos", *TOY, "--set", "run.name=gone").exit_code == 0
    assert lamic("clean", "gone").exit_code == 0
    (k, record), = cache.Cache(workdir).entries().items()
    assert record["stage"] == "demos"
    return workdir, k


def test_gc_keeps_an_entry_a_worker_holds_between_its_lookup_and_its_read(unused):
    root, k = unused
    store = cache.Cache(root)
    with store.computing(k):  # a worker of a sweep, at the stage of this key
        hit = store.lookup(k, "demos")
        assert hit is not None
        before = everything(root)
        result = lamic("gc")
        assert result.exit_code == 0, result.stderr
        assert result.stdout == ("removed 0 of 1 cache entries: no run holds their results; kept 1 in use by another "
                                 "lamic process (a later gc removes them)\n")
        assert everything(root) == before  # not a file gone, nor a lock left
        reused = store.materialized(hit, "demos")  # the worker's read
    assert "t" in reused.datasets
    result = lamic("gc")  # the worker is done: the entry goes now
    assert result.stdout == "removed 1 of 1 cache entries: no run holds their results\n"
    assert cache.Cache(root).entries() == {}
    assert not list((root / "runs" / ".cache" / "locks").iterdir())


def test_gc_keeps_an_entry_a_run_took_after_gc_first_read_the_runs(unused, monkeypatch):
    """A worker publishes the entry into its run, and lets go of the key, between gc's first
    reading of the runs and gc's taking the key: read again under the lock, the entry is in use."""
    root, k = unused
    store = cache.Cache(root)
    taken = store.path(k) / "artifact.h5"
    lock = cache.Cache._lock

    def late_worker(self, key, *, wait):
        (root / "runs" / "late").mkdir(exist_ok=True)
        shutil.copy(taken, root / "runs" / "late" / "demos.h5")
        return lock(self, key, wait=wait)

    monkeypatch.setattr(cache.Cache, "_lock", late_worker)
    assert lamic("gc").stdout == "removed 0 of 1 cache entries: no run holds their results\n"
    assert list(cache.Cache(root).entries()) == [k]


def test_gc_removes_the_unused_entries_and_keeps_the_used(workdir):
    assert lamic("demos", *TOY, "--set", "run.name=kept").exit_code == 0
    assert lamic("demos", *TOY, "--set", "run.name=other", "--set", "demos.bump=0.04").exit_code == 0
    assert lamic("clean", "other").exit_code == 0
    assert lamic("gc", "--dry-run").stdout == "would remove 1 of 2 cache entries\n"
    assert lamic("gc").stdout == "removed 1 of 2 cache entries: no run holds their results\n"
    assert lamic("demos", *TOY, "--set", "run.name=third").stdout.count("reused from the stage cache") == 1


def test_gc_creates_nothing_where_there_is_no_cache_and_leaves_no_lock_folder(unused):
    root, k = unused
    shutil.rmtree(root / "runs" / ".cache" / "locks")  # as a cache copied without its locks
    assert lamic("gc").stdout == "removed 1 of 1 cache entries: no run holds their results\n"
    assert sorted(p.name for p in (root / "runs" / ".cache").iterdir()) == [k[:2]]  # no locks/ made
    shutil.rmtree(root / "runs")
    for args in (["gc"], ["gc", "--dry-run"]):
        assert lamic(*args).exit_code == 0
        assert not (root / "runs").exists()


def test_gc_holds_a_bounded_number_of_lock_files_open_at_once(workdir, monkeypatch):
    """Each lock held is an open file: gc takes the unused keys in batches of LOCK_BATCH, so a cache
    of more unused entries than the open-file limit is collected whole."""
    for k, bump in enumerate((0.03, 0.04, 0.05)):
        assert lamic("demos", *TOY, "--set", f"run.name=gone{k}", "--set", f"demos.bump={bump}").exit_code == 0
    assert lamic("clean", "gone0", "gone1", "gone2").exit_code == 0
    monkeypatch.setattr(cache, "LOCK_BATCH", 2)
    held, most = set(), [0]
    lock, release = cache.Cache._lock, cache.Cache._release

    def counted_lock(self, k, *, wait):
        fd = lock(self, k, wait=wait)
        held.add(k)
        most[0] = max(most[0], len(held))
        return fd

    def counted_release(self, k, fd):
        held.discard(k)
        return release(self, k, fd)

    monkeypatch.setattr(cache.Cache, "_lock", counted_lock)
    monkeypatch.setattr(cache.Cache, "_release", counted_release)
    assert lamic("gc").stdout == "removed 3 of 3 cache entries: no run holds their results\n"
    assert most[0] == 2 and cache.Cache(workdir).entries() == {}


def test_a_worker_whose_lock_folder_a_gc_removes_meanwhile_makes_it_again(unused, monkeypatch):
    root, k = unused
    store = cache.Cache(root)
    shutil.rmtree(root / "runs" / ".cache" / "locks")
    real_open, removed = cache.os.open, []

    def open_after_gc(path, *args, **kwargs):  # a gc's rmdir of its own locks/ between mkdir and open
        if not removed and str(path).endswith(k):
            removed.append(path)
            (root / "runs" / ".cache" / "locks").rmdir()
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(cache.os, "open", open_after_gc)
    with store.computing(k):
        assert store.lookup(k, "demos") is not None
    assert removed
