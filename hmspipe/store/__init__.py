"""The results store: every file layout of hmspipe, the journal of a running sweep, its lock,
checksums and provenance (docs/STORE.md).

- files: labels, provenance, atomic writes, checksums, `open_store`, the one-case layout;
- journal: the append-only record of finished cases, the store lock, clean-up of torn files;
- hdf: the one file format (checksums everywhere, the digest), written whole or in place;
- guards: what is checked before anything is computed (writable, replaceable, size, disk);
- scenes: the layout of a scene's store, the file written in place, `run_sweep`;
- info: what a store holds, verified (`hmspipe info`);
- library: `stability_map` and `eigenvalue_loci` as Datasets.
"""

from .branches import branches_dataset, branches_json
from .files import (
    KINDS,
    SERIES_DIMS,
    case_dataset,
    labelled,
    merge_records,
    open_store,
    provenance,
)
from .guards import check_output, check_size, check_writable, estimate
from .hdf import ENGINE, DiskFull, publish, verify, write_dataset
from .journal import StoreLock, journal_path, read_journal
from .library import case_inputs, eigenvalue_loci, stability_map
from .scenes import Layout, SweepSink, Table, parts_dir, run_sweep

__all__ = [
    "branches_dataset",
    "branches_json",
    "ENGINE",
    "DiskFull",
    "KINDS",
    "SERIES_DIMS",
    "Layout",
    "StoreLock",
    "SweepSink",
    "Table",
    "case_dataset",
    "case_inputs",
    "check_output",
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
    "verify",
    "stability_map",
    "write_dataset",
]
