"""Reading artifacts without the pipeline: every dataset in one call, a run's parameters merged.

``load`` returns every dataset of an artifact as (values, unit), through ``Artifact``; the stage
that wrote it is the one the file records (its root attribute ``stage``), read through the same
checked path, so that the store needs to know no pipeline. ``artifact_configs`` merges the config
sections every complete artifact of a run folder was computed with (``lamic compare``'s table).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import StageOrderError
from pipeline.store.artifact import Artifact, shown
from pipeline.store.integrity import READ_ERRORS, check_file, damaged, reading
from pipeline.store.lowlevel import Reader, plain

if TYPE_CHECKING:
    import numpy as np

# A stage's name as an artifact records it: it is printed in messages, so nothing that breaks a line.
_STAGE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


def artifact_configs(folder: Path) -> dict:
    """The config sections every complete artifact in a run folder was computed with, merged."""
    merged: dict = {}
    for path in sorted(Path(folder).glob("*.h5")):
        try:
            with reading(path, path.stem) as f:
                if not f.attrs.get("complete", False):
                    continue
                config = json.loads(plain(f.attrs["config"]))
            if isinstance(config, dict):
                merged.update(config)
        except (StageOrderError, *READ_ERRORS):
            continue  # a damaged artifact says nothing about parameters
    return merged


def recorded_stage(path: Path) -> tuple[str, tuple]:
    """The stage that wrote the artifact at ``path``, as its root attribute ``stage`` records it,
    and the file's identity as checked (``Artifact``'s ``known``). The file is read as
    ``Artifact`` reads it: one missing, unreadable, not HDF5 or damaged is refused in one line,
    and so is a ``stage`` that is no stage's name."""
    path = Path(path)
    identity = check_file(path, None)
    with reading(path, None, identity) as f:
        stage = Reader(f).attrs().get("stage")
    if not (isinstance(stage, str) and _STAGE_NAME.fullmatch(stage)):
        raise damaged(path, None, "attribute 'stage' is missing" if stage is None else f"attribute 'stage' is {shown(stage)}")
    return stage, identity


def load(path: Path | str, stage: str | None = None) -> dict[str, tuple[np.ndarray, str]]:
    """Every dataset of an artifact, by its slash-separated name (sorted), as (values, unit):
    ``values, unit = load("runs/toy/cdmp.h5")["rollouts/fajen/x"]``.

    ``stage`` is the stage that wrote it; by default the one the file records (``recorded_stage``),
    so a renamed copy reads as well. The file is read through ``Artifact``: one missing,
    incomplete, of another stage or damaged is a LamicError (a StageOrderError) naming it, never a
    traceback. Whether the content is still what was written (``Artifact.content_hash`` against
    its ``content_sha256``) is not checked here.
    """
    path = Path(path)
    if stage is None:
        stage, known = recorded_stage(path)
        art = Artifact(path, stage, known)
    else:
        art = Artifact(path, stage)
    names = art.dataset_names()
    with reading(art.path, stage, art.identity) as f:
        ranks = {name: len(f[name].shape or ()) for name in names}
    return {name: (art.array(name, (None,) * ranks[name]), art.units(name)) for name in names}
