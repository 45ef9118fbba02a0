"""Sweeps that survive anything: lost workers, kills, signals, a second writer, bad input.

Each test runs the real command in a subprocess where a kill is involved, and compares what
it leaves against an uninterrupted run of the same scene (numeric variables bit for bit,
wall times excepted): the reference is independent of how the run was cut.
"""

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
from hmspipe.store import journal_path, open_store, read_journal

SCENE = """\
name: robust
numerics: {modes: 3, rtol: 1.0e-7, truncation: false}
sweep:
  U: 5:13:12
  P: [0, 40]
outputs: [envelope]
"""

# cases that run to t_max: a run is still busy when it is interrupted, whatever the machine
SLOW = SCENE.replace(  # no settling test before 10^4 cycles, no watch: every case runs to t_max
    "truncation: false}",
    "truncation: false, t_max: 150.0}\nsettle: {min_cycles: 10000, classify_after: 1000.0}",
)

MAP = """\
name: map
numerics: {modes: 4, truncation: false}
sweep:
  beta: 0.05:0.3:40
  P: 0:40:12
outputs: [linear_ucr]
"""


def sweep_cmd(scene, store, *extra):
    return [sys.executable, "-m", "hmspipe.cli", "sweep", str(scene), "-o", str(store),
            "--quiet", *extra]  # fmt: skip


def wait_for(store: Path, records: int, proc, limit=120.0):
    deadline = time.time() + limit
    while time.time() < deadline:
        if journal_path(store).exists() and len(read_journal(store, None)) >= records:
            return
        assert proc.poll() is None, "the sweep ended before the moment to interrupt it"
        time.sleep(0.02)
    raise AssertionError("no progress")


def children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("reference")
    out = {}
    for name, text in (("sweep", SCENE), ("map", MAP), ("slow", SLOW)):
        scene = write(d, text, f"{name}.yaml")
        assert main(["sweep", str(scene), "-o", str(d / f"{name}.h5"), "--workers", "1",
                     "--quiet"]) == 0  # fmt: skip
        out[name] = open_store(d / f"{name}.h5")
    return out


def resume(scene, store, workers="2"):
    return main(["sweep", str(scene), "-o", str(store), "--workers", workers, "--resume",
                 "--quiet"])  # fmt: skip


@pytest.mark.slow
def test_a_killed_pool_worker_is_a_lost_task_to_rerun_not_a_failure(tmp_path, reference):
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", "2"), cwd=tmp_path)
    wait_for(store, 4, proc)
    victims = children(proc.pid)
    assert victims, "no pool worker found"
    os.kill(victims[-1], signal.SIGKILL)
    assert proc.wait(timeout=300) == 0
    ds = open_store(store)
    assert "worker error" not in " ".join(ds.reason.values.ravel().astype(str))
    values_equal(reference["sweep"], ds)
    assert not journal_path(store).exists()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigkill_of_the_parent_keeps_finished_cases_and_resume_completes(tmp_path, reference,
                                                                         workers):  # fmt: skip
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", workers), cwd=tmp_path,
                            start_new_session=True)  # fmt: skip
    wait_for(store, 5, proc)
    workers_pids = children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)  # the parent alone: its workers must follow it
    proc.wait()
    deadline = time.time() + 10
    while any(alive(p) for p in workers_pids) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in workers_pids), "pool workers outlived their parent"
    kept = len(read_journal(store, None))
    assert kept >= 5
    assert resume(scene, store, workers) == 0
    values_equal(reference["sweep"], open_store(store))


def test_sigterm_stops_like_ctrl_c_and_keeps_the_cases(tmp_path, reference):
    scene = write(tmp_path, SLOW)
    store = tmp_path / "s.h5"
    proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", "2"), cwd=tmp_path,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    wait_for(store, 3, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Terminated" in err and "Traceback" not in err
    raw = xr.open_dataset(store, engine="h5netcdf").load()  # a plain reader sees the cases
    assert (raw.status.values != "").sum() >= 3
    assert resume(scene, store) == 0
    values_equal(reference["slow"], open_store(store))


def test_a_map_is_journaled_parallel_and_resumable(tmp_path, reference):
    scene = write(tmp_path, MAP)
    store = tmp_path / "m.h5"
    proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", "2"), cwd=tmp_path,
                            start_new_session=True)  # fmt: skip
    wait_for(store, 32, proc)
    assert len(children(proc.pid)) == 2  # a pool, not one core
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = len(read_journal(store, None))
    assert 32 <= before < 480
    summary = {}
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep

    summary = run_sweep(load_scene(scene), store, workers=2, resume=True, quiet=True)
    assert summary["computed"] == 480 - before  # nothing computed twice
    values_equal(reference["map"], open_store(store))


def test_a_second_writer_is_refused_with_the_holder_named(tmp_path):
    scene = write(tmp_path, SLOW)  # cases that run to t_max: the first writer is still busy
    store = tmp_path / "s.h5"
    proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", "1"), cwd=tmp_path)
    try:
        wait_for(store, 1, proc)
        for extra in (["--resume"], ["--force"]):
            res = subprocess.run(sweep_cmd(scene, store, *extra), capture_output=True,
                                 text=True, cwd=tmp_path)  # fmt: skip
            assert res.returncode == 2
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1 and "is being written by process" in lines[0], res.stderr
            assert f"process {proc.pid}" in lines[0]
    finally:
        assert proc.wait(timeout=300) == 0
    assert open_store(store).status.values.astype(str).all()


def one_line_exit_2(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("Error: ") and "Traceback" not in err
    return err


@pytest.mark.parametrize("sweep_text", [
    "sweep: {U: 0:10:10000000}\n",
    "sweep: {U: 0:10:1000, beta: 0.1:0.2:1000, P: 0:40:1000}\n",
    "sweep: {U: 0:10:1000000, beta: 0.1:0.2:1000000}\n",
])  # fmt: skip
def test_a_scene_too_large_is_refused_at_once(tmp_path, capsys, sweep_text):
    """Refused from the axes' counts: nothing of the size of the scene is built (the 10^7
    values alone would be 80 MB)."""
    import tracemalloc

    scene = write(tmp_path, sweep_text)
    store = tmp_path / "big.h5"
    tracemalloc.start()
    try:
        err = one_line_exit_2(["sweep", str(scene), "-o", str(store)], capsys)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 * 2**20
    assert "scene.yaml" in err
    assert not store.exists() and not journal_path(store).exists()


def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    scene = write(tmp_path, SCENE)
    afile = tmp_path / "file.h5"
    afile.write_text("")
    for target in (Path("/sys/x.h5"), afile / "x.h5", tmp_path):
        err = one_line_exit_2(["sweep", str(scene), "-o", str(target)], capsys)
        assert str(target) in err
    from hmspipe import runner

    def no_work(*args, **kwargs):
        raise AssertionError("a case was computed before the output was checked")

    monkeypatch.setattr(runner, "linear_result", no_work)
    monkeypatch.setattr(runner, "steady_result", no_work)
    err = one_line_exit_2(["stability", "--beta", "0.1:0.3:50", "-o", "/sys/m.h5"], capsys)
    assert "/sys/m.h5" in err
    err = one_line_exit_2(["simulate", "--U", "12", "-o", "/sys/c.h5"], capsys)
    assert "/sys/c.h5" in err


def test_an_unwritable_figure_and_an_unreachable_scheduler(tmp_path, capsys, reference):
    store = tmp_path / "s.h5"
    reference["sweep"].to_netcdf(store, engine="h5netcdf")
    err = one_line_exit_2(["plot", str(store), "-o", "/sys/f.png"], capsys)
    assert "/sys/f.png" in err
    scene = write(tmp_path, SCENE)
    out = tmp_path / "d.h5"
    err = one_line_exit_2(["sweep", str(scene), "-o", str(out), "--scheduler",
                           "tcp://127.0.0.1:9"], capsys)  # fmt: skip
    assert "scheduler" in err
    assert not out.exists() and not journal_path(out).exists()


BAD_VALUES = {
    "settle:\n  perturbation_deg: .inf\n": ["settle.perturbation_deg", ":2:"],
    "settle:\n  perturbation_deg: 1.0e+6\n": ["settle.perturbation_deg", "90"],
    "settle:\n  min_cycles: 1.0e+9\n": ["settle.min_cycles", ":2:"],
    "pipe:\n  alpha: -0.1\n": ["pipe.alpha", "alpha >= 0", ":2:"],
    "field:\n  P: .inf\n": ["field.P", ":2:"],
    "field:\n  angle_deg: 500\n": ["field.angle_deg", "500", "degrees"],
    "sweep: {U: [9]}\nname: a\nname: b\n": ["name", "given twice", ":3:"],
}


@pytest.mark.parametrize("text", list(BAD_VALUES))
def test_bad_values_name_their_key_and_touch_nothing(tmp_path, capsys, reference, text):
    store = tmp_path / "s.h5"
    reference["sweep"].to_netcdf(store, engine="h5netcdf")
    before = checksum(store)
    body = text if "sweep" in text else text + "sweep: {U: [9]}\n"
    scene = write(tmp_path, body, "bad.yaml")
    for extra in ([], ["--force"], ["--resume"]):
        err = one_line_exit_2(["sweep", str(scene), "-o", str(store), *extra], capsys)
        for piece in BAD_VALUES[text]:
            assert piece in err, (piece, err)
    assert checksum(store) == before


def test_a_bad_set_is_blamed_on_the_set(tmp_path, capsys):
    scene = write(tmp_path, SCENE)
    err = one_line_exit_2(["sweep", str(scene), "--set", "pipe.beta=3"], capsys)
    assert "--set pipe.beta" in err and "scene.yaml" not in err


def test_torn_temporaries_are_cleaned_and_damage_is_refused(tmp_path, capsys, reference):
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    torn = tmp_path / ".s.h5.abc123.tmp"
    torn.write_bytes(b"")
    assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 0
    assert not torn.exists()
    values_equal(reference["sweep"], open_store(store))
    size = store.stat().st_size
    data = bytearray(store.read_bytes())
    hits = 0
    for offset in range(4096, size - 4096, max(4096, size // 12)):
        damaged = tmp_path / f"d{offset}.h5"
        copy = bytearray(data)
        copy[offset : offset + 4096] = bytes(4096)
        damaged.write_bytes(bytes(copy))
        code = main(["sweep", str(scene), "-o", str(damaged), "--resume", "--quiet"])
        err = capsys.readouterr().err
        if code == 2:
            assert err.count("\n") == 1 and str(damaged) in err and "Traceback" not in err
            hits += 1
            assert main(["plot", str(damaged), "-o", str(tmp_path / "p.png")]) == 2
            capsys.readouterr()
        else:  # the zeros fell where the file held zeros or free space: the data are intact
            assert code == 0
            values_equal(reference["sweep"], open_store(damaged))
    assert hits >= 1


def global_heap_collections(data: bytes) -> list[int]:
    """Offsets of the HDF5 global heap collections of a file ("GCOL", version 1)."""
    found, pos = [], 0
    while (at := data.find(b"GCOL", pos)) >= 0:
        if data[at + 4] == 1 and data[at + 5 : at + 8] == bytes(3):
            found.append(at)
        pos = at + 4
    return found


def test_a_zeroed_global_heap_is_one_line_not_a_read_that_never_ends(tmp_path, capsys,
                                                                       reference):  # fmt: skip
    """HDF5 2.0 walks a global heap collection (the dimension scales' references, the one
    metadata without a checksum) until its end; zeroed objects inside it stop the walk from
    advancing, and reading the file never returns. Every way in refuses such a file with one
    line: plot, resume, -o over it, info."""
    from hmspipe.store.hdf import heap_damage

    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 0
    data = store.read_bytes()
    assert heap_damage(store) is None
    collections = global_heap_collections(data)
    assert collections
    damaged = tmp_path / "heap.h5"
    copy = bytearray(data)
    at = collections[-1]
    copy[at + 16 : at + 4096] = bytes(4096 - 16)  # every object of the collection, zeroed
    damaged.write_bytes(bytes(copy))
    assert "global heap" in heap_damage(damaged)  # checked first: the reads below would hang
    for args in (
        ["plot", str(damaged), "-o", str(tmp_path / "p.png")],
        ["sweep", str(scene), "-o", str(damaged), "--resume", "--quiet"],
        ["stability", "--beta", "0.142", "-o", str(damaged)],
        ["info", str(damaged)],
    ):
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(damaged) in err and "Traceback" not in err, args
    assert damaged.read_bytes() == bytes(copy)


@pytest.mark.parametrize("lengths", [4, 8])
def test_the_heap_check_reads_valid_files_of_either_length_size(tmp_path, lengths):
    """A valid file with variable-length strings in its global heap passes the check, with
    HDF5's default 8-byte lengths and with 4-byte ones (both heap headers padded to 8
    bytes), and the same file with its heap objects zeroed does not."""
    import h5py

    from hmspipe.store.hdf import heap_damage

    path = tmp_path / f"len{lengths}.h5"
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    fcpl.set_sizes(8, lengths)
    with h5py.File(h5py.h5f.create(bytes(path), h5py.h5f.ACC_TRUNC, fcpl=fcpl)) as f:
        f.create_dataset("names", data=np.array(["a", "bb", "c" * 100], dtype=object),
                         dtype=h5py.string_dtype())  # fmt: skip
    assert heap_damage(path) is None
    with h5py.File(path) as f:
        assert f["names"][2] == b"c" * 100
    data = bytearray(path.read_bytes())
    at = global_heap_collections(bytes(data))[0]
    header = 8 + lengths + (-(8 + lengths) % 8)
    data[at + header : at + 4096] = bytes(4096 - header)
    path.write_bytes(bytes(data))
    assert "global heap" in heap_damage(path)


def test_the_store_is_written_in_place_and_carries_provenance(tmp_path):
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep
    from hmspipe.sources import kernels_fingerprint

    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    seen = set()

    class Spy:
        def isatty(self):
            return True

        def write(self, s):
            if store.exists():
                seen.add(store.stat().st_ino)

        def flush(self):
            pass

    run_sweep(load_scene(scene), store, workers=1, stream=Spy(), write_every=0.0)
    seen.add(store.stat().st_ino)
    assert len(seen) == 1  # never replaced by a rewritten copy
    attrs = open_store(store).attrs
    assert attrs["kernels_fingerprint"] == f"{kernels_fingerprint():015x}"
    for k in ("hmspipe_version", "numpy_version", "scipy_version", "numba_version", "host"):
        assert attrs[k], k
    if (Path(__file__).resolve().parents[1] / ".git").exists():
        assert len(attrs["git_commit"]) == 40 and attrs["git_dirty"] in ("true", "false")


@pytest.mark.slow
def test_a_killed_dask_worker_is_survived(tmp_path, reference):
    distributed = pytest.importorskip("distributed")
    import threading

    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep

    scene = write(tmp_path, SCENE)
    store = tmp_path / "d.h5"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:  # fmt: skip
        with distributed.Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
            killed = []

            def kill_one():
                deadline = time.time() + 120
                while time.time() < deadline:
                    if journal_path(store).exists() and len(read_journal(store, None)) >= 3:
                        os.kill(pids[0], signal.SIGKILL)
                        killed.append(pids[0])
                        return
                    time.sleep(0.01)

            t = threading.Thread(target=kill_one)
            t.start()
            summary = run_sweep(load_scene(scene), store, scheduler=cluster.scheduler_address,
                                quiet=True)  # fmt: skip
            t.join()
    assert killed, "the sweep ended before a worker could be killed"
    assert summary["complete"] and not summary["counts"].get("failed")
    values_equal(reference["sweep"], open_store(store))


def test_uniform_magnetization_has_a_label_that_sel_accepts(tmp_path):
    from hmspipe.config import parse_scene
    from hmspipe.runner import run_sweep

    scene = parse_scene("numerics: {modes: 2, truncation: false}\nsweep: {U: [4, 8], n: "
                        "[uniform, 5]}\n", "n.yaml")  # fmt: skip
    run_sweep(scene, tmp_path / "n.h5", quiet=True)
    ds = open_store(tmp_path / "n.h5")
    uniform = ds.sel(pattern="uniform")
    assert np.isinf(float(uniform.n))
    values_equal(uniform, ds.sel(n=np.inf))
    assert float(ds.sel(pattern="1 - s^5").n) == 5.0
