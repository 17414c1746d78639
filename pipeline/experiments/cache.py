"""The stage cache: a stage computed once for every run under one root (issue 16).

A stage's *key* is the sha256 of everything its result depends on: the stage, the config sections
it reads, its seed if it draws, the content of its input artifacts, the bytes of its input files,
its code (pipeline.codehash) and lamic's version. Two runs whose stage has the same key compute
the same thing, so the second takes the first's result: a sweep over obstacle positions computes
demos, fit and fuse once.

The cache lives in runs/.cache/ beside the runs: runs/.cache/<k[:2]>/<k>/ holds the artifact
(artifact.h5), the report files the stage wrote (files/<name>) and entry.json, which lists them
with their hashes. The files are hard links to the run's own, so the cache costs no space
(a copy where the file system has no hard links); lamic only ever replaces a published file,
never writes into it, so a link never sees a later write of its run.

* An entry appears whole or not at all: it is built in a temp folder and renamed into place, and
  of two writers of one key the second finds it there and drops its own (equal) copy.
* One key is computed by one process at a time: ``computing`` holds an flock on
  runs/.cache/locks/<k>, so a sweep's workers that reach the same stage together wait for the
  first instead of computing it again.
* An entry is checked before it is used (the artifact's content against entry.json and every
  file's sha256); a damaged one is removed and the stage computed.
* A stage whose output names its run (a report, ``Stage.shared`` False) is not cached.

`lamic gc` removes the entries no run links to any more (``collect``), each while holding its
key's lock, so never between a worker's lookup and its read of the entry: a key another process
holds is kept for a later gc.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

from pipeline import store
from pipeline.store import Artifact
from pipeline.errors import LamicError, StageOrderError

FOLDER = ".cache"  # under runs/
ENTRY = "entry.json"
LOCK_BATCH = 256  # keys gc locks at once: each holds a file open, and the open files are bounded


def key(stage, config_sections: dict, seed: int | None, inputs: dict[str, str], code: dict[str, str]) -> str:
    """The cache key of a stage's result. ``inputs`` is what the runner records as its inputs:
    artifact file name -> content hash, input file path -> sha256."""
    import pipeline

    return store.sha256_text(store.canonical_json({
        "stage": stage.name,
        "config": config_sections,
        "seed": seed,
        "inputs": inputs,
        "code": code,
        "lamic": pipeline.__version__,
    }))


class Cache:
    """The stage cache of the runs under ``root`` (root/runs/.cache)."""

    def __init__(self, root: Path):
        self.folder = Path(root) / "runs" / FOLDER

    def path(self, k: str) -> Path:
        return self.folder / k[:2] / k

    @contextmanager
    def computing(self, k: str):
        """Hold key ``k`` while its stage is looked up and, on a miss, computed and stored: a
        second process asking for the same key waits here, then finds the entry. The lock file is
        removed when done, while held, so a process that locked it once it was gone takes the
        lock again."""
        fd = self._lock(k, wait=True)
        try:
            yield
        finally:
            self._release(k, fd)

    def _lock(self, k: str, *, wait: bool) -> int | None:
        """Lock key ``k``'s lock file, runs/.cache/locks/<k> (created if missing): the locked
        descriptor, or None if another process holds it and not ``wait``."""
        lock = self.folder / "locks" / k
        for _ in range(100):
            try:
                lock.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
            except FileNotFoundError:  # a gc removed the locks folder it had made in between: make it again
                continue
            except OSError as err:
                raise LamicError(f"{lock.parent}: cannot use the stage cache: {err.strerror or err}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)  # its holder removes the file as it ends
                return None
            try:
                same = os.stat(lock, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                return fd
            os.close(fd)
        raise LamicError(f"{lock}: the cache lock keeps being removed; try again")

    def _release(self, k: str, fd: int) -> None:
        try:
            (self.folder / "locks" / k).unlink()  # while held: a process waiting on this file takes the lock again
        except OSError:
            pass
        os.close(fd)

    def lookup(self, k: str, stage: str) -> tuple[Path, dict[str, Path], dict] | None:
        """The checked entry of key ``k``: (artifact path, report files by name, entry record), or
        None if there is none; a damaged entry is removed and counts as none."""
        folder = self.path(k)
        try:
            record = json.loads((folder / ENTRY).read_text())
            art = Artifact(folder / "artifact.h5", stage)
            if art.content_hash() != record["content"] or art.attrs.get("content_sha256") != record["content"]:
                raise ValueError("artifact changed")
            files = {rel: folder / "files" / rel for rel in record["files"]}
            for rel, digest in record["files"].items():
                if store.file_digest(files[rel], stage) != digest:
                    raise ValueError(f"{rel} changed")
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError, StageOrderError):
            shutil.rmtree(folder, ignore_errors=True)
            return None
        return folder / "artifact.h5", files, record

    def store(self, k: str, stage: str, artifact: Path, files: dict[str, Path], run: str) -> None:
        """Enter a published artifact and its report files (by name) under key ``k``."""
        final = self.path(k)
        if (final / ENTRY).exists():
            return
        tmp = self.folder / f"tmp-{os.getpid()}-{uuid.uuid4().hex}"
        try:
            (tmp / "files").mkdir(parents=True)
            _link(artifact, tmp / "artifact.h5")
            digests = {}
            for rel, path in files.items():
                (tmp / "files" / rel).parent.mkdir(parents=True, exist_ok=True)
                _link(path, tmp / "files" / rel)
                digests[rel] = store.file_digest(tmp / "files" / rel, stage)
            content = Artifact(tmp / "artifact.h5", stage).attrs["content_sha256"]
            record = {"stage": stage, "content": content, "files": digests, "computed_by": run}
            (tmp / ENTRY).write_text(json.dumps(record, indent=2) + "\n")
            final.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.rename(tmp, final)
            except OSError:  # another writer entered the same key first
                pass
        except OSError:
            pass  # a cache that cannot be written is no error: the run has its result
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def entries(self) -> dict[str, dict]:
        """Every complete entry's record, by key."""
        out = {}
        if self.folder.is_dir():
            for entry in self.folder.glob(f"??/*/{ENTRY}"):
                try:
                    out[entry.parent.name] = json.loads(entry.read_text())
                except (OSError, ValueError):
                    continue
        return out

    def unused(self, runs: list[Path] | None = None) -> list[str]:
        """The keys of the entries no artifact of the run folders ``runs`` (default: every run
        under the cache's root, ``run_folders``) holds, by content."""
        used = self._used(self.run_folders() if runs is None else runs)
        return [k for k, record in self.entries().items() if record.get("content") not in used]

    def run_folders(self) -> list[Path]:
        """The folder of every run under the cache's root (pipeline.names.run_names)."""
        from pipeline.names import run_names

        runs = self.folder.parent
        return [runs / name for name in run_names(runs)]

    @staticmethod
    def _used(runs: list[Path]) -> set:
        """The content hashes of the artifacts of the run folders ``runs``."""
        from pipeline.stages import PIPELINES

        writer = {stage.output: stage.name for stages in PIPELINES.values() for stage in stages}
        used = set()
        for folder in runs:
            for path in folder.glob("*.h5"):
                try:
                    used.add(Artifact(path, writer.get(path.name, "")).attrs.get("content_sha256"))
                except (OSError, StageOrderError):
                    continue
        return used

    def collect(self, runs: list[Path] | None = None) -> tuple[list[str], list[str]]:
        """Remove every entry no artifact of the run folders ``runs`` (default: every run,
        ``run_folders``) holds, and the temp folders of writers interrupted over an hour ago;
        the keys removed, and the unused keys kept because another process holds their lock.

        Each entry goes while its key's lock is held (``computing``'s), so never between a
        worker's lookup and its read of it; a key in use is skipped, not waited for. With the
        locks held, the runs are read again: a worker that published an entry into a run after
        the first reading, and then let go of its key, keeps it."""
        candidates = self.unused(runs)
        removed: list[str] = []
        busy: list[str] = []
        had_locks = (self.folder / "locks").is_dir()
        try:
            for start in range(0, len(candidates), LOCK_BATCH):  # a bounded number of lock files open at once
                gone, kept = self._collect(candidates[start:start + LOCK_BATCH], runs)
                removed += gone
                busy += kept
        finally:
            if candidates and not had_locks:
                try:
                    (self.folder / "locks").rmdir()  # gc made it: leave the cache as it found it
                except OSError:
                    pass
        for stray in self.folder.glob("tmp-*"):
            try:
                if time.time() - stray.stat().st_mtime > 3600:
                    shutil.rmtree(stray, ignore_errors=True)
            except OSError:
                continue
        return removed, busy

    def _collect(self, candidates: list[str], runs: list[Path] | None) -> tuple[list[str], list[str]]:
        """``collect`` for some unused keys: those removed, and those another process holds."""
        held: dict[str, int] = {}
        busy = []
        try:
            for k in candidates:
                fd = self._lock(k, wait=False)
                if fd is None:
                    busy.append(k)
                else:
                    held[k] = fd
            used = self._used(self.run_folders() if runs is None else runs) if held else set()
            entries = self.entries()
            removed = [k for k in held if k in entries and entries[k].get("content") not in used]
            for k in removed:
                shutil.rmtree(self.path(k), ignore_errors=True)
        finally:
            for k, fd in held.items():
                self._release(k, fd)
        return removed, busy

    def materialized(self, hit: tuple[Path, dict[str, Path], dict], stage: str):
        """A cache entry as the StageResult its stage returned: datasets, its own attributes and
        report files, ready to publish into another run."""
        from pipeline.store import Data
        from pipeline.stages.base import StageResult

        path, files, record = hit
        art = Artifact(path, stage)
        return StageResult(
            datasets={name: Data(values, units) for name, (values, units) in store.load(path, stage).items()},
            attrs={k: v for k, v in art.attrs.items() if k not in WRITTEN_BY_LAMIC},
            files={rel: p.read_bytes() for rel, p in files.items()},
            summary=f"reused from the stage cache (computed by run {record.get('computed_by', '?')})",
            reused_from=str(record.get("computed_by", "?")),
        )


# The attributes write_artifact sets itself (pipeline.store.publish._prepare and _image); the rest are
# the stage's own. The runner adds "code" again when it publishes.
WRITTEN_BY_LAMIC = {"schema", "stage", "run", "config", "config_sha256", "inputs", "seed", "files", "code",
                    "lamic_version", "created_utc", "content_sha256", "complete"}


def _link(source: Path, target: Path) -> None:
    """Hard-link ``source`` as ``target``, or copy it where the file system cannot link."""
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)
