"""Helpers of the store tests (test_sweep, test_robust, test_nothing_lost): a scene file, a
file's checksum, two stores compared variable by variable, a command that must fail in one
line."""

import hashlib
from pathlib import Path

import numpy as np
import xarray as xr


def write(tmp_path, text, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def checksum(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def values_equal(a: xr.Dataset, b: xr.Dataset, skip=("wall_s",)):
    """Every variable but `skip` equal (numbers bit for bit, NaN where NaN), and the coords."""
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        if k in skip:
            continue
        x, y = a[k].values, b[k].values
        if x.dtype.kind in "fc":
            assert np.array_equal(x, y, equal_nan=True), k
        else:
            assert np.array_equal(x.astype(str), y.astype(str)), k
    for k in a.coords:
        assert np.array_equal(a[k].values, b[k].values), k


def one_line_exit_2(main, args, capsys, code=2):
    """Run the CLI's main; it must fail with `code` and one line on stderr, no traceback."""
    got = main(args)
    err = capsys.readouterr().err
    assert got == code, err
    assert err.count("\n") == 1 and err.startswith("Error: ") and "Traceback" not in err, err
    return err
