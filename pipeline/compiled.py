"""numba's ``njit``, its machine code cached under the code it bakes in (issue 26, class 11).

numba's ``cache=True`` keys a function's machine code on its own source file alone. A kernel
compiles in more than that file: the functions it calls from other modules (inlined), and the
module-level constants it reads, which numba freezes into the machine code as literals.
core.rollout_kernel reads core.fields' ``_CANCELLATION`` and ``_PARALLEL``; core.dynamics inlines
core.rollout_kernel's ``_placements``. An edit there left numba's cache valid: the stage went stale
(its code hash saw the edit) and reran on the old machine code, so its result did not move.

Here a kernel module's cache lives in a folder named after the code hash of that module and of
every lamic module it imports (pipeline.codehash.module_code, the rule of the stages'
code freshness). An edit that can change the machine code moves the cache to a new folder and the
kernels compile afresh; a comment or a docstring moves nothing. The folder is in the module's
__pycache__, or under NUMBA_CACHE_DIR when the user set one. Folders of the module's other code
versions are removed from its own __pycache__. Where no folder can be written, the kernels compile in
every process rather than fall back to numba's unkeyed cache.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import sys
import uuid
from pathlib import Path

import numba

PREFIX = "lamic-"  # lamic-<module>-<code key>/: the cache folders this module makes


def njit(module: str, **options):
    """``numba.njit(cache=True, **options)`` for a function of the lamic module named ``module``
    (pass ``__name__``), its cache in ``cache_folder(module)``; uncached where there is none."""
    folder = cache_folder(module)

    def decorate(function):
        if folder is None:
            return numba.njit(**options)(function)
        # numba's cache locator reads CACHE_DIR when the function is decorated, and only then
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(folder)
        try:
            return numba.njit(cache=True, **options)(function)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate


def code_key(module: str, root: Path | None = None) -> str:
    """The code hash of lamic module ``module`` and every lamic module it imports (16 hex digits)."""
    from pipeline import codehash

    code = codehash.module_code(module, root)
    return hashlib.sha256(json.dumps(code, sort_keys=True).encode()).hexdigest()[:16]


@functools.cache
def cache_folder(module: str) -> Path | None:
    """The writable folder that holds the machine code of ``module``'s kernels at its current code,
    created; None where none can be written."""
    own = Path(sys.modules[module].__file__).parent / "__pycache__"
    base = Path(numba.config.CACHE_DIR) if numba.config.CACHE_DIR else own
    stem = module.rsplit(".", 1)[-1]
    folder = base / f"{PREFIX}{stem}-{code_key(module)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}-{uuid.uuid4().hex}"
        probe.touch()
        probe.unlink()
    except OSError:
        return None
    if base == own:  # another checkout may share a user's NUMBA_CACHE_DIR: prune only our own
        for other in base.glob(f"{PREFIX}{stem}-*"):
            if other != folder:
                shutil.rmtree(other, ignore_errors=True)
    return folder
