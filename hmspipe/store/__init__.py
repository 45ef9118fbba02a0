"""The results store: every file layout of hmspipe, the journal of a running sweep, its lock,
checksums and provenance (docs/STORE.md). It receives records and results and writes them;
it computes nothing (hmspipe.runner does).

- hdf: the one file format (checksums everywhere, the digest), written whole or in place;
- files: labels, provenance, `open_store`, the one-case and loci layouts;
- journal: the append-only record of finished cases, the store lock, clean-up of torn files;
- scenes: the layout of a scene's store, the file written in place, its sinks;
- branches: the layout of continued branches;
- boundaries: the layout of stability boundaries in two parameters (ragged curves);
- design: the layout of magnetization designs (optima, lam(s), histories, loci);
- guards: what is checked before anything is computed (writable, replaceable, size, disk);
- info: what a store holds, verified (`hmspipe info`).
"""

from .boundaries import boundaries_dataset, boundaries_json
from .branches import branches_dataset, branches_json
from .design import design_dataset, design_docs
from .files import (
    KINDS,
    SERIES_DIMS,
    case_dataset,
    case_inputs,
    labelled,
    loci_dataset,
    merge_records,
    open_store,
    provenance,
)
from .guards import check_output, check_size, check_writable, estimate, store_kind
from .hdf import ENGINE, DiskFull, publish, verify, write_dataset
from .journal import StoreLock, journal_path, read_journal
from .scenes import Layout, SweepSink, Table, journaled_cases, parts_dir, stored_dims

__all__ = [
    "boundaries_dataset",
    "boundaries_json",
    "branches_dataset",
    "branches_json",
    "design_dataset",
    "design_docs",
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
    "estimate",
    "journal_path",
    "journaled_cases",
    "labelled",
    "loci_dataset",
    "merge_records",
    "open_store",
    "parts_dir",
    "provenance",
    "publish",
    "read_journal",
    "store_kind",
    "stored_dims",
    "verify",
    "write_dataset",
]
