"""The results store: every file layout of hmspipe, the journal of a running sweep, its lock,
checksums and provenance (docs/STORE.md).

- files: labels, provenance, atomic writes, checksums, `open_store`, the one-case layout;
- journal: the append-only record of finished cases, the store lock, clean-up of torn files;
- scenes: the layout of a scene's store, the file written in place, `run_sweep`;
- library: `stability_map` and `eigenvalue_loci` as Datasets.
"""

from .branches import branches_dataset, branches_json
from .files import (
    ENGINE,
    KINDS,
    SERIES_DIMS,
    case_dataset,
    labelled,
    merge_records,
    open_store,
    provenance,
    publish,
    write_dataset,
)
from .journal import StoreLock, journal_path, read_journal
from .library import case_inputs, eigenvalue_loci, stability_map
from .scenes import (
    Layout,
    SweepSink,
    Table,
    check_size,
    check_writable,
    estimate,
    parts_dir,
    run_sweep,
)

__all__ = [
    "branches_dataset",
    "branches_json",
    "ENGINE",
    "KINDS",
    "SERIES_DIMS",
    "Layout",
    "StoreLock",
    "SweepSink",
    "Table",
    "case_dataset",
    "case_inputs",
    "check_size",
    "check_writable",
    "eigenvalue_loci",
    "estimate",
    "journal_path",
    "labelled",
    "merge_records",
    "open_store",
    "parts_dir",
    "provenance",
    "publish",
    "read_journal",
    "run_sweep",
    "stability_map",
    "write_dataset",
]
