"""The compiled kernels' machine code follows the code it bakes in (issue 26, class 11).

numba's own cache keys a function on its source file alone; pipeline.compiled keys it on the code of
its module and of every lamic module it imports. The first test shows both on a two-module kernel in a
copy of the package: numba's cache serves the old constant, lamic's the new one.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

from pipeline import compiled

REPO = Path(__file__).resolve().parents[1]

PROBE = '''\
import numba

from pipeline.compiled import njit
from pipeline.core.probe_value import SCALE


@njit(__name__)
def keyed(x):
    return SCALE * x


@numba.njit(cache=True)
def unkeyed(x):
    return SCALE * x
'''


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "code"
    shutil.copytree(REPO / "pipeline", root / "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _run(root: Path) -> list[str]:
    out = subprocess.run([sys.executable, "-c", "from pipeline.core.probe_kernel import keyed, unkeyed; print(keyed(1.5), unkeyed(1.5))"],
                         cwd=root, env={**{k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}, "PYTHONPATH": str(root)},
                         capture_output=True, text=True, check=True)  # the caches in the copy's __pycache__
    return out.stdout.split()


def test_an_edited_constant_that_a_kernel_bakes_in_moves_its_result(tmp_path):
    root = _copy(tmp_path)
    value = root / "pipeline" / "core" / "probe_value.py"
    value.write_text("SCALE = 2.0\n")
    (root / "pipeline" / "core" / "probe_kernel.py").write_text(PROBE)
    assert _run(root) == ["3.0", "3.0"]
    assert list((root / "pipeline" / "core" / "__pycache__").glob("lamic-probe_kernel-*/*/*.nbi")), "nothing was cached"
    value.write_text("SCALE = 3.0\n")
    # numba's own cache serves the machine code of the old constant; the keyed one compiles anew
    assert _run(root) == ["4.5", "3.0"]
    folders = list((root / "pipeline" / "core" / "__pycache__").glob("lamic-probe_kernel-*"))
    assert len(folders) == 1, "the old code version's cache was kept"


def test_the_kernels_cache_keys_follow_what_they_bake_in_and_nothing_else(tmp_path):
    root = _copy(tmp_path)
    core = root / "pipeline" / "core"
    modules = ("pipeline.core.rollout_kernel", "pipeline.core.dynamics")
    before = {m: compiled.code_key(m, root) for m in modules}
    assert before == {m: compiled.code_key(m) for m in modules}  # the copy is today's code

    fields = core / "fields.py"
    fields.write_text(fields.read_text() + "\n# a comment changes no machine code\n")
    assert {m: compiled.code_key(m, root) for m in modules} == before

    text = fields.read_text()
    assert "_CANCELLATION = 1e-2" in text
    fields.write_text(text.replace("_CANCELLATION = 1e-2", "_CANCELLATION = 2e-2"))
    after = {m: compiled.code_key(m, root) for m in modules}
    assert after["pipeline.core.rollout_kernel"] != before["pipeline.core.rollout_kernel"]

    kernel = core / "rollout_kernel.py"  # core.dynamics inlines its _placements
    kernel.write_text(kernel.read_text() + "\n_EDITED = 1\n")
    assert compiled.code_key("pipeline.core.dynamics", root) != after["pipeline.core.dynamics"]


def test_every_compiled_function_of_lamic_is_cached_by_its_code():
    """No module compiles with numba's own, file-keyed cache: each jit goes through pipeline.compiled."""
    offenders = []
    for path in sorted((REPO / "pipeline").rglob("*.py")):
        if path.name == "compiled.py" and path.parent.name == "pipeline":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            named = isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("numba") and any(
                a.name in ("jit", "njit", "vectorize", "guvectorize", "cfunc", "generated_jit") for a in node.names)
            attr = isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "numba"
            if named or attr:
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert offenders == []
