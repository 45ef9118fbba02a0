"""Sweeps and the store: crash safety, resume, executors, bad scenes (issue 4)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from store_checks import checksum, values_equal, write

from hmspipe.cli import main
from hmspipe.config import ConfigError, load_scene, parse_scene
from hmspipe.runner import run_sweep
from hmspipe.store import journal_path, open_store, read_journal

ROOT = Path(__file__).resolve().parents[1]

SMALL = """\
name: small
numerics: {modes: 3, rtol: 1.0e-7}
sweep:
  U: 5:13:5
  P: [0, 40]
outputs: [envelope, traces, linear_ucr]
"""


@pytest.fixture(scope="module")
def serial_store(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    scene = parse_scene(SMALL, "small.yaml")
    run_sweep(scene, d / "serial.h5", workers=1, quiet=True)
    return open_store(d / "serial.h5", kind="sweep")


def test_store_layout(serial_store):
    ds = serial_store
    assert ds.attrs["hmspipe_kind"] == "sweep"
    assert dict(ds.sizes) == {"U": 5, "P": 2, "s": 201, "phase": 256}
    for k in ("status", "period", "theta_tip_max_deg", "eta_tip_min", "zeta_tip_max",
              "sigma_max", "error_estimate", "theta_tip_deg", "sigma_env_max", "U_cr"):  # fmt: skip
        assert k in ds, k
        assert "long_name" in ds[k].attrs and "units" in ds[k].attrs, k
    assert "shape_x" not in ds and "sigma" not in ds  # not asked for, not stored
    assert ds.U_cr.dims == ("P",)
    assert set(ds.status.values.ravel()) <= {"stable", "periodic", "static"}
    below = ds.U.values[:, None] < ds.U_cr.values[None, :]
    assert np.all(ds.status.values[below] == "stable")


def test_one_and_two_workers_give_the_same_store(serial_store, tmp_path):
    scene = parse_scene(SMALL, "small.yaml")
    run_sweep(scene, tmp_path / "two.h5", workers=2, quiet=True)
    values_equal(serial_store, open_store(tmp_path / "two.h5"))


def test_dask_local_cluster_gives_the_same_store(serial_store, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
        worker_dashboard_address=None, processes=True,
    ) as cluster:  # fmt: skip
        scene = parse_scene(SMALL, "small.yaml")
        run_sweep(scene, tmp_path / "dask.h5", scheduler=cluster.scheduler_address, quiet=True)
    values_equal(serial_store, open_store(tmp_path / "dask.h5"))


KILL_SCENE = """\
name: kill
numerics: {modes: 4, rtol: 1.0e-9}
sweep:
  U: 6:14:9
  P: [0, 40]
  n: [uniform, 5]
outputs: [traces]
"""


@pytest.mark.slow
def test_sigkill_keeps_whole_cases_and_resume_completes(tmp_path):
    scene_path = write(tmp_path, KILL_SCENE)
    store = tmp_path / "kill.h5"
    cmd = [sys.executable, "-m", "hmspipe.cli", "sweep", str(scene_path), "-o", str(store),
           "--workers", "2", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True)
    journal = journal_path(store)
    deadline = time.time() + 120
    while time.time() < deadline:
        if store.exists() and journal.exists() and len(read_journal(store, None)) >= 6:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    # the file itself opens with plain xarray and holds only whole cases
    raw = xr.open_dataset(store, engine="h5netcdf").load()
    done = raw.status.values != ""
    assert 1 <= done.sum() < done.size
    for k in ("period", "theta_tip_max_deg", "eta_tip_max", "sigma_max"):
        assert np.all(np.isnan(raw[k].values[~done]))
    periodic = raw.status.values == "periodic"
    assert np.all(np.isfinite(raw.theta_tip_deg.values[periodic]))
    merged = open_store(store)  # with the journal's cases written after the last flush
    assert (merged.status.values != "").sum() >= done.sum()
    # resume computes only the rest and gives exactly the uninterrupted result
    code = main(["sweep", str(scene_path), "-o", str(store), "--workers", "2", "--resume",
                 "--quiet"])  # fmt: skip
    assert code == 0
    assert not journal.exists()
    full = tmp_path / "full.h5"
    assert main(["sweep", str(scene_path), "-o", str(full), "--workers", "1", "--quiet"]) == 0
    values_equal(open_store(full), open_store(store))


BAD = {
    "unknown key": ("pipe: {beta: 0.142, gamma: 18.9, alpah: 0.01}\nsweep: {U: [8]}\n",
                    ["pipe.alpah", "did you mean 'alpha'", ":1:"]),
    "unknown section": ("numerix: {modes: 4}\nsweep: {U: [8]}\n",
                        ["numerix", "did you mean 'numerics'", ":1:"]),
    "unknown axis": ("sweep:\n  U: [8]\n  bta: [0.1]\n",
                     ["sweep.bta", "did you mean 'beta'", ":3:"]),
    "wrong type": ("numerics:\n  modes: four\nsweep: {U: [8]}\n",
                   ["numerics.modes", "four", ":2:"]),
    "out of range": ("pipe:\n  beta: 1.5\nsweep: {U: [8]}\n", ["beta", "1.5", "0 < beta < 1"]),
    "axis out of range": ("sweep:\n  U: [8]\n  n: [5, -2]\n", ["sweep.n", "-2", ":3:"]),
    "empty axis": ("sweep:\n  U: []\n", ["sweep.U", "empty", ":2:"]),
    "empty range": ("sweep:\n  U: 1:2:0\n", ["sweep.U", "empty"]),
    "no U": ("sweep:\n  P: [0, 40]\n", ["sweep", "U"]),
    "bad output": ("sweep: {U: [8]}\noutputs: [traces, shape]\n",
                   ["outputs[1]", "did you mean 'shapes'"]),
    "not YAML": ("sweep: {U: [8]\n  P: [0\n", ["not valid YAML", ":"]),
    "not a mapping": ("- 1\n- 2\n", ["mapping"]),
}  # fmt: skip


@pytest.fixture(scope="module")
def existing_store(tmp_path_factory):
    d = tmp_path_factory.mktemp("existing")
    scene = write(d, "numerics: {modes: 2}\nsweep: {U: [4, 8]}\n", "good.yaml")
    assert main(["sweep", str(scene), "-o", str(d / "store.h5"), "--workers", "1", "--quiet"]) == 0
    return d / "store.h5"


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_scene_names_file_key_line_and_leaves_the_store(kind, tmp_path, existing_store, capsys):
    text, expected = BAD[kind]
    scene = write(tmp_path, text, "bad.yaml")
    before = checksum(existing_store)
    for extra in ([], ["--resume"], ["--force"]):
        code = main(["sweep", str(scene), "-o", str(existing_store), "--quiet", *extra])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.count("\n") == 1 and err.startswith("Error: ") and "Traceback" not in err
        assert "bad.yaml" in err
        for piece in expected:
            assert piece in err, (piece, err)
        assert checksum(existing_store) == before


def test_unreadable_and_binary_scene(tmp_path, existing_store, capsys):
    before = checksum(existing_store)
    missing = tmp_path / "missing.yaml"
    assert main(["sweep", str(missing), "-o", str(existing_store)]) == 2
    assert "missing.yaml" in capsys.readouterr().err
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(256)))
    assert main(["sweep", str(binary), "-o", str(existing_store)]) == 2
    assert "binary.yaml" in capsys.readouterr().err
    assert checksum(existing_store) == before


def test_another_scene_into_a_store_is_refused_unless_forced(tmp_path, existing_store, capsys):
    other = write(tmp_path, "numerics: {modes: 2}\nsweep: {U: [4, 9]}\n", "other.yaml")
    before = checksum(existing_store)
    assert main(["sweep", str(other), "-o", str(existing_store), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["sweep", str(other), "-o", str(existing_store), "--resume", "--quiet"]) == 2
    assert "different scene" in capsys.readouterr().err
    assert checksum(existing_store) == before
    copy = tmp_path / "copy.h5"
    copy.write_bytes(existing_store.read_bytes())
    assert main(["sweep", str(other), "-o", str(copy), "--force", "--quiet"]) == 0
    assert list(open_store(copy).U.values) == [4.0, 9.0]


def test_foreign_or_corrupt_store_is_refused(tmp_path, capsys):
    scene = write(tmp_path, "numerics: {modes: 2}\nsweep: {U: [4]}\n")
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not an hdf5 file at all")
    before = checksum(junk)
    assert main(["sweep", str(scene), "-o", str(junk), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "junk.h5" in err and "Traceback" not in err
    assert checksum(junk) == before
    import h5py

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    assert main(["sweep", str(scene), "-o", str(foreign), "--resume"]) == 2
    assert "not an hmspipe store" in capsys.readouterr().err


def test_overrides_layer_on_the_scene(tmp_path):
    scene = write(tmp_path, SMALL)
    sc = load_scene(scene, ["numerics.rtol=1e-9", "sweep.U=[7, 8]"])
    assert sc.config["numerics"]["rtol"] == 1e-9
    assert sc.axes["U"] == [7, 8]
    with pytest.raises(ConfigError, match="numerics.rtl"):
        load_scene(scene, ["numerics.rtl=1e-9"])


def test_continuation_runs_lines_in_order_and_both_ways(tmp_path):
    text = ("numerics: {modes: 3}\nsweep: {U: [6.5, 8, 10]}\n"
            "continuation: {direction: both}\n")  # fmt: skip
    scene = parse_scene(text, "cont.yaml")
    run_sweep(scene, tmp_path / "cont.h5", workers=1, quiet=True)
    ds = open_store(tmp_path / "cont.h5")
    assert list(ds.direction.values) == ["up", "down"]
    assert ds.status.sizes == {"U": 3, "direction": 2}
    assert set(ds.status.values.ravel()) <= {"periodic", "stable"}


@pytest.mark.slow
def test_demo_scene_documented_variables(tmp_path):
    out = tmp_path / "demo.h5"
    assert main(["sweep", str(ROOT / "configs" / "demo.yaml"), "-o", str(out), "--quiet"]) == 0
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert set(ds.sizes) == {"U", "P", "n", "s", "phase"}
    for k in ("status", "period", "theta_tip_max_deg", "theta_tip_min_deg", "eta_tip_max",
              "eta_tip_min", "zeta_tip_max", "zeta_tip_min", "sigma_max", "sigma_min",
              "sigma_env_max", "theta_tip_deg", "U_cr", "error_estimate", "wall_s"):  # fmt: skip
        assert k in ds.data_vars, k
    assert np.isinf(ds.n.values).any()  # uniform is n = inf
