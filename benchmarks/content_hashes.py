"""Every artifact's content hash and every metrics.json, for the shipped configs at seeds 0-4.

A restructure must leave these identical (issue 21). Run it once with the old code and once with
the new, each writing JSON, then diff the two files::

    python benchmarks/content_hashes.py --out before.json            # in a checkout of the old code
    python benchmarks/content_hashes.py --out after.json
    python benchmarks/content_hashes.py --diff before.json after.json

The runs are made in a fresh temporary working folder (``--keep DIR`` to keep them). The arm config's
seeds 1-4 are its report's companion runs (``icub_transport-seed1`` ...), so one ``lamic run`` makes
all five; each toy config is run once per seed under its own name.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py

# the configs of the code under test (PYTHONPATH may point at another checkout)
import pipeline  # noqa: E402

ROOT = Path(pipeline.__file__).resolve().parent.parent
TOYS = ("toy", "toy_straight")
ARM = "icub_transport"
SEEDS = range(5)
# provenance (not content), and the code and the inputs' content hashes, which name code files
PROVENANCE_FILES = {"report.md", "report.html"}
# attributes a change added on purpose (issue 21: the median run stored once), hashed with and
# without them, so that the rest of the artifact can be shown unchanged
ADDED = {"crkr.h5": frozenset({"median_run"})}
NOT_RESULT = {"created_utc", "lamic_version", "seed", "complete", "content_sha256", "run", "code", "inputs"}


def _lamic(cwd: Path, *args: str) -> None:
    cmd = [sys.executable, "-m", "cli", "run", "--quiet", *args]
    subprocess.run(cmd, cwd=cwd, check=True)


def _make_runs(work: Path) -> None:
    shutil.copytree(ROOT / "configs", work / "configs")
    for toy in TOYS:
        for seed in SEEDS:
            _lamic(work, "-c", f"configs/{toy}.yaml", "--set", f"run.seed={seed}",
                   "--set", f"run.name={toy}_s{seed}")
    _lamic(work, "-c", f"configs/{ARM}.yaml")


def result_hash(f: h5py.File, also_leave_out: frozenset = frozenset()) -> str:
    """sha256 over an artifact's datasets (name, dtype, shape, unit, bytes) and the attributes that
    say what was computed, leaving out the code it ran and the content hashes of its inputs (which
    record their code): what a move of code must leave unchanged. Written independently of the
    store, so it reads the old code's files and the new code's alike. A report.h5's ``files``
    names the sha256 of report.md, whose provenance block differs between checkouts, so its
    result hash differs too; its figures and tables are compared one by one instead."""
    digest = hashlib.sha256()
    for key in sorted(set(f.attrs) - NOT_RESULT - also_leave_out):
        value = f.attrs[key]
        value = value.decode() if isinstance(value, bytes) else value
        digest.update(f"attr:{key}={value!r}\n".encode())
    names: list[str] = []
    f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    for name in sorted(names):
        dset = f[name]
        units = dset.attrs.get("units", b"")
        digest.update(f"data:{name}:{dset.dtype.str}:{dset.shape}:{units!r}\n".encode())
        digest.update(dset[()].tobytes())
    return digest.hexdigest()


def _collect(work: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    for h5 in sorted((work / "runs").glob("*/*.h5")):
        with h5py.File(h5, "r") as f:
            out[f"{h5.parent.name}/{h5.name}"] = str(f.attrs["content_sha256"])
            out[f"{h5.parent.name}/{h5.name} result"] = result_hash(f)
            if h5.name in ADDED:
                out[f"{h5.parent.name}/{h5.name} result less {', '.join(sorted(ADDED[h5.name]))}"] = result_hash(f, ADDED[h5.name])
            # a report's files: every figure and table by its sha256; report.md and report.html
            # also carry the provenance block (commit, date), so they differ between checkouts
            for name, digest in sorted(json.loads(f.attrs.get("files", "{}")).items()):
                if name not in PROVENANCE_FILES:
                    out[f"{h5.parent.name}/{name}"] = digest
    for metrics in sorted((work / "reports").glob("*/metrics.json")):
        out[f"{metrics.parent.name}/metrics.json"] = hashlib.sha256(metrics.read_bytes()).hexdigest()
    return out


def _diff(before: Path, after: Path) -> int:
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    keys = sorted(set(a) | set(b))
    changed = [k for k in keys if a.get(k) != b.get(k)]
    for k in changed:
        print(f"differs: {k}  {a.get(k, '(missing)')[:12]} -> {b.get(k, '(missing)')[:12]}")
    print(f"{len(keys) - len(changed)} of {len(keys)} identical")
    return 1 if changed else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--keep", type=Path, help="make the runs in this folder and keep them")
    ap.add_argument("--diff", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--collect", type=Path, metavar="DIR", help="only read the runs kept in DIR")
    args = ap.parse_args()
    if args.diff:
        return _diff(*args.diff)
    if args.collect:
        hashes = _collect(args.collect)
        text = json.dumps(hashes, indent=1, sort_keys=True)
        args.out.write_text(text + "\n") if args.out else print(text)
        return 0
    work = args.keep or Path(tempfile.mkdtemp(prefix="lamic-hashes-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        _make_runs(work)
        hashes = _collect(work)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    text = json.dumps(hashes, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text + "\n")
    else:
        print(text)
    print(f"{len(hashes)} hashes", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
