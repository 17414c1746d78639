"""HDF5 artifacts: one file per stage output, published atomically, with provenance.

Layout of ``runs/<run>/<stage>.h5``:

* a 512-byte user block (HDF5 skips it) naming the sha256 of every byte after it: a reader that
  finds it matching knows the file holds the bytes lamic wrote (pipeline.store.userblock);
* root attributes: ``schema``, ``stage``, ``run`` (the run the artifact belongs to), ``config``
  (the validated sections as canonical JSON), ``config_sha256``, ``inputs`` (JSON: input file
  name -> content hash), ``seed``, ``lamic_version``, ``created_utc``, ``files`` (JSON: report
  file, relative to reports/<run>/ -> sha256, for stages that also write files outside the run
  folder), ``code`` (JSON: lamic file -> hash of the code the stage ran, pipeline.codehash),
  ``content_sha256``, and ``complete`` written last;
* datasets under slash-separated names, each with a ``units`` attribute.

The content hash covers the datasets (name, dtype, shape, bytes, units) and the attributes that
describe what was computed. It leaves out ``created_utc``, ``lamic_version``, ``seed`` and
``run``: two identical computations have the same content hash, though their files differ
byte-wise, a stage that draws no random numbers gives the same content whatever the seed, and
equal computations in two runs are equal (the stage cache, pipeline.experiments.cache).

Writing goes through ``Publication``: a stage's artifact (built in memory and checked) and its
report files are staged as temp files and published together, or not at all. Reading goes
through ``reading``, the one place where a file that is not what belongs there (not a regular
file, unreadable, not HDF5, damaged) becomes a one-line StageOrderError naming it.

Reading an artifact from Python takes one line: ``load`` returns every dataset as a numpy array
with its unit, through ``Artifact`` (so a damaged or incomplete file is refused with one line)::

    from pipeline.store import load; data = load("runs/toy/cdmp.h5")
    values, unit = data["rollouts/fajen/x"]          # an ndarray (201, 2) and "m"

pandas cannot open these files itself (``pd.read_hdf`` needs PyTables, and the layout is plain
h5py datasets, not a pandas store); make a DataFrame per dataset instead, e.g.
``pd.DataFrame(data["rollouts/fajen/x"][0], columns=["x_0", "x_1"])``, or write the CSV files
`lamic export RUN STAGE --csv DIR` makes (pipeline/experiments/export.py: one per dataset, units in the
header) and ``pd.read_csv`` them.

The modules, from the bottom up (each imports only those above it, and nothing of the pipeline
but pipeline.errors: the store sits below the stages):

* ``hashing``: canonical JSON, sha256, the content hash rule and ``SCHEMA``;
* ``userblock``: the seal in the user block, written and checked;
* ``publish``: ``Data``, ``Publication`` and its one-file forms, temp files, the test hooks;
* ``lowlevel``: reading an open file through h5py's low-level API (``lamic status``'s speed);
* ``integrity``: ``reading``, the checks and the sandbox before HDF5 parses a file, ``Damaged``;
* ``artifact``: ``Artifact``, its attributes validated and its datasets read with their shapes checked;
* ``loader``: ``load`` and ``artifact_configs``.

numpy and h5py are imported by the functions that use them, not with these modules: the CLI
imports the store for every command, and `lamic --help` needs neither (issue 13, a fast start).
"""

from __future__ import annotations

from pipeline.store.artifact import Artifact
from pipeline.store.hashing import SCHEMA, canonical_json, sha256_bytes, sha256_text
from pipeline.store.integrity import Damaged, file_digest, file_kind
from pipeline.store.loader import artifact_configs, load
from pipeline.store.publish import (
    HOLD_AT_ENV,
    HOLD_ENV,
    TMP_MARK,
    Data,
    Publication,
    stage_file,
    write_artifact,
    write_file_atomic,
)

__all__ = [
    "HOLD_AT_ENV", "HOLD_ENV", "SCHEMA", "TMP_MARK", "Artifact", "Damaged", "Data", "Publication", "artifact_configs",
    "canonical_json", "file_digest", "file_kind", "load", "sha256_bytes", "sha256_text", "stage_file",
    "write_artifact", "write_file_atomic",
]
