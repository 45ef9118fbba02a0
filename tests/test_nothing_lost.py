"""Nothing lost, whatever happens: an output that exists, a full disk, a scene resumed with its
axes in another order, a lost Dask scheduler, a flipped byte, hostile input, a signal at any
moment, words that mislead.

Where a run is cut, what it leaves and its resume are compared with an uninterrupted run of
the same scene (numbers bit for bit, wall times excepted): the reference does not depend on
how the run was cut.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from faults import Scheduler, small_disk
from store_checks import checksum, one_line_exit_2, values_equal, write

from hmspipe import cli
from hmspipe.cli import main
from hmspipe.errors import StoreError
from hmspipe.store import journal_path, open_store, read_journal

SCENE = """\
name: lost
numerics: {modes: 3, rtol: 1.0e-7, truncation: false}
sweep:
  U: 5:13:12
  P: [0, 40]
outputs: [envelope]
"""
# the same computation with its axes in the other order
REORDERED = SCENE.replace("  U: 5:13:12\n  P: [0, 40]\n", "  P: [0, 40]\n  U: 5:13:12\n")
# every case runs to t_max: a run is still busy when it is cut, whatever the machine
SLOW = SCENE.replace(
    "truncation: false}",
    "truncation: false, t_max: 150.0}\nsettle: {min_cycles: 10000, classify_after: 1000.0}",
)


def sweep_cmd(scene, store, *extra):
    return [sys.executable, "-m", "hmspipe.cli", "sweep", str(scene), "-o", str(store),
            "--quiet", *extra]  # fmt: skip


def wait_for(store: Path, records: int, proc, limit=120.0):
    """Until the journal holds `records` cases (a hang guard, not a timing test)."""
    deadline = time.time() + limit
    while time.time() < deadline:
        if journal_path(store).exists() and len(read_journal(store, None)) >= records:
            return
        assert proc.poll() is None, "the sweep ended before the moment to cut it"
        time.sleep(0.02)
    raise AssertionError("no progress")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("reference")
    out = {}
    for name, text in (("sweep", SCENE), ("slow", SLOW)):
        scene = write(d, text, f"{name}.yaml")
        assert main(["sweep", str(scene), "-o", str(d / f"{name}.h5"), "--workers", "1",
                     "--quiet"]) == 0  # fmt: skip
        out[name] = open_store(d / f"{name}.h5")
        out[name + "_path"] = d / f"{name}.h5"
    return out


def stop_after(monkeypatch, n: int):
    """The sweep in this process is interrupted (as by Ctrl-C) once n cases are journaled."""
    from hmspipe.store import scenes

    real = scenes.SweepSink.add
    seen = {"n": 0}

    def add(self, rec):
        if seen["n"] >= n:
            raise KeyboardInterrupt()
        real(self, rec)
        seen["n"] += 1

    monkeypatch.setattr(scenes.SweepSink, "add", add)


# ------------------------------------------------------------------------ outputs


def test_o_never_replaces_what_it_did_not_write(tmp_path, capsys, reference):
    """`-o` onto a finished sweep (issue: stability -o replaced it) is refused by every
    command unless --force; a file that is not a store (the scene itself) is never replaced;
    nor a store beside an unfinished sweep's journal."""
    scene = write(tmp_path, SCENE)
    store = tmp_path / "p20.h5"
    shutil.copy(reference["sweep_path"], store)
    before = checksum(store)
    commands = [
        ["stability", "--beta", "0.142"],
        ["stability", "--beta", "0.1,0.2"],
        ["stability", "--argand", "--U-range", "0:5:3"],
        ["simulate", "--U", "8", "--modes", "2"],
        ["continue", "--U", "6:7"],
        ["sweep", str(write(tmp_path, SCENE.replace("lost", "other"), "o.yaml"))],
    ]
    for cmd in commands:
        err = one_line_exit_2(main, cmd + ["-o", str(store)], capsys)
        assert "p20.h5" in err and "--force" in err or "--resume" in err, err
        assert checksum(store) == before
    text = scene.read_text()
    for cmd in commands:
        err = one_line_exit_2(main, cmd + ["-o", str(scene), "--force"], capsys)
        assert "scene.yaml" in err and ("not an hmspipe store" in err or "scene file" in err)
    err = one_line_exit_2(main, ["sweep", str(scene), "-o", str(scene), "--force"], capsys)
    assert "scene file itself" in err
    assert scene.read_text() == text
    journal_path(store).write_bytes(b"")  # an unfinished sweep's journal beside it
    err = one_line_exit_2(main, ["stability", "--beta", "0.142", "-o", str(store)], capsys)
    assert "journal" in err and checksum(store) == before
    journal_path(store).unlink()
    assert main(["stability", "--beta", "0.142", "-o", str(store), "--force"]) == 0
    assert open_store(store).attrs["hmspipe_kind"] == "stability_map"


# ------------------------------------------------------------------------ a full disk


def test_a_full_disk_stops_the_sweep_keeps_the_journal_and_resume_completes(tmp_path, reference):
    """The disk fills under a running sweep: one line naming the store, the free space and
    what is needed, exit 3, the journal kept and nothing reported complete; once space is
    freed, --resume gives the uninterrupted store (issue: 'store complete' with NaN traces,
    the journal deleted, a segmentation fault)."""
    with small_disk(tmp_path) as disk:
        if disk is None:
            pytest.skip("no small file system and no C compiler for the ENOSPC injection")
        scene = write(tmp_path, SLOW)
        store = disk.folder / "s.h5"
        proc = subprocess.Popen(sweep_cmd(scene, store, "--workers", "1"), cwd=tmp_path,
                                env=disk.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)  # fmt: skip
        wait_for(store, 3, proc)
        disk.fill()
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 3, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        assert "s.h5" in lines[0] and "disk is full" in lines[0] and "need about" in lines[0]
        assert "--resume" in lines[0] and "complete" not in out + err
        kept = len(read_journal(store, None))
        assert kept >= 3
        disk.free()
        res = subprocess.run(
            sweep_cmd(scene, store, "--workers", "1", "--resume"),
            cwd=tmp_path,
            env=disk.env,
            capture_output=True,
            text=True,
        )
        assert res.returncode == 0, res.stderr
        values_equal(reference["slow"], open_store(store))
        assert not journal_path(store).exists()


def test_a_store_larger_than_the_free_disk_is_refused_at_once(tmp_path, capsys, monkeypatch):
    from hmspipe.store import guards

    free = 200_000  # bytes: less than 24 cases' series and their journal
    monkeypatch.setattr(guards.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(
        10**9, 10**9 - free, free))  # fmt: skip
    scene = write(tmp_path, SCENE.replace("[envelope]", "[envelope, shapes]"))
    store = tmp_path / "s.h5"
    err = one_line_exit_2(main, ["sweep", str(scene), "-o", str(store)], capsys)
    assert "need about" in err and "free in" in err
    assert not store.exists() and not journal_path(store).exists()


# ------------------------------------------------------------- a reordered scene


def test_a_resume_with_the_axes_in_another_order_finishes_the_same_store(tmp_path, monkeypatch,
                                                                         reference):  # fmt: skip
    """Killed part-way and resumed with {P, U} for {U, P} (axes of different lengths): the
    cases are filed by their values in the store's order, nothing is computed twice, and the
    store is the uninterrupted one (issue: 'complete' with 29 of 81 cells wrong, or a
    broadcasting traceback)."""
    first, second = write(tmp_path, SCENE, "a.yaml"), write(tmp_path, REORDERED, "b.yaml")
    store = tmp_path / "s.h5"
    with monkeypatch.context() as m:
        stop_after(m, 7)
        assert main(["sweep", str(first), "-o", str(store), "--workers", "1", "--quiet"]) == 130
    assert len(read_journal(store, None)) == 7
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep

    summary = run_sweep(load_scene(second), store, resume=True, quiet=True)
    assert summary["complete"] and summary["computed"] == 24 - 7
    values_equal(reference["sweep"], open_store(store))
    fresh = tmp_path / "fresh.h5"  # a new store of the second order is the transpose
    assert main(["sweep", str(second), "-o", str(fresh), "--workers", "1", "--quiet"]) == 0
    values_equal(reference["sweep"], open_store(fresh).transpose("U", "P", ...))


# ------------------------------------------------------------- a lost scheduler


@pytest.mark.slow
def test_a_lost_dask_scheduler_stops_the_sweep_and_resume_computes_the_rest(tmp_path, reference):
    """The scheduler is killed under a running sweep: no case is recorded failed (issue:
    every unfinished case a permanent 'failed' with CancelledError), the run stops with one
    line and exit 3, and --resume on the local pool finishes the uninterrupted store."""
    pytest.importorskip("distributed")
    scene = write(tmp_path, SLOW)
    store = tmp_path / "s.h5"
    cluster = Scheduler(tmp_path)
    try:
        proc = subprocess.Popen(sweep_cmd(scene, store, "--scheduler", cluster.address),
                                cwd=tmp_path, stderr=subprocess.PIPE, text=True)  # fmt: skip
        wait_for(store, 3, proc)
        cluster.kill_scheduler()
        _, err = proc.communicate(timeout=300)
    finally:
        cluster.close()
    assert proc.returncode == 3, err
    assert "scheduler was lost" in err and "--resume" in err and "Traceback" not in err
    kept = open_store(store)
    assert "failed" not in set(kept.status.values.ravel().astype(str))
    assert main(["sweep", str(scene), "-o", str(store), "--resume", "--workers", "2",
                 "--quiet"]) == 0  # fmt: skip
    values_equal(reference["slow"], open_store(store))


def test_the_dask_clients_own_error_logs_never_reach_the_terminal():
    """On a lost scheduler distributed.client logs its reconnection failure with a traceback
    through a handler and level of its own (Dask's logging configuration), so quieting the
    'distributed' logger alone let it through (a CI run printed it). Whatever the timing, a
    client made by the pool leaves every Dask logger silent below CRITICAL: checked in a
    process of its own, where the handlers write to the real stderr."""
    pytest.importorskip("distributed")
    code = (
        "import logging\n"
        "import distributed\n"  # its configuration sets the child loggers up at import
        "from hmspipe.runner import pool\n"
        "pool.quiet_dask_logs()\n"  # what pool._dask_client does before it connects
        "for name in ('distributed', 'distributed.client', 'distributed.comm', 'tornado'):\n"
        "    logging.getLogger(name).error('Traceback (most recent call last):')\n"
        "print('done')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0 and "done" in proc.stdout, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr


# ------------------------------------------------------------- a flipped byte


def _stores(tmp_path, reference) -> dict:
    """One store of every kind, each written by the command that makes it."""
    from hmspipe.orbits import Branches
    from hmspipe.store import branches_dataset, write_dataset

    out = {"sweep": reference["sweep_path"]}
    for name, cmd in (("stability_map", ["stability", "--beta", "0.1,0.2", "--P", "0,40"]),
                      ("eigenvalue_loci", ["stability", "--argand", "--U-range", "0:10:5"]),
                      ("steady_state", ["simulate", "--U", "8", "--modes", "2"])):  # fmt: skip
        out[name] = tmp_path / f"{name}.h5"
        assert main([*cmd, "-o", str(out[name])]) == 0
    point = {"U": 7.0, "period": 0.3, "stable": True, "branch": 0, "kind": "cycle",
             "multipliers": np.array([0.5 + 0.1j]), "theta_tip_max_deg": 20.0}  # fmt: skip
    br = Branches(hopf={"U": 6.2, "frequency": 17.0, "criticality": "supercritical", "l1": -1.0},
                  bifurcations=[{"kind": "fold", "U": 7.5, "branch": 0}], points=[point] * 3,
                  branches=[{"id": 0}], wall_s=0.1, evaluations=1)  # fmt: skip
    out["branches"] = write_dataset(branches_dataset({(): br}, {}, {"P": 0.0}, 2),
                                    tmp_path / "branches.h5")  # fmt: skip
    return out


def _places(path: Path):
    """(what, byte offset) of a byte inside every stored array and scalar, and inside the
    attributes that say what the file holds."""
    with h5py.File(path, "r") as f:
        for name in f:
            d = f[name]
            if not isinstance(d, h5py.Dataset) or d.id.get_storage_size() == 0:
                continue
            if d.chunks is None:
                yield f"{name} (contiguous)", d.id.get_offset() + d.id.get_storage_size() // 2
            else:
                info = d.id.get_chunk_info(0)
                yield f"{name} (chunk 0)", info.byte_offset + info.size // 2
    blob = path.read_bytes()
    for needle in (b"hmspipe_kind", b"long_name", b'"modes"'):
        at = blob.find(needle)
        if at >= 0:
            yield f"attribute text {needle.decode()}", at + 2


@pytest.mark.parametrize("kind", ["sweep", "stability_map", "eigenvalue_loci", "steady_state",
                                  "branches"])  # fmt: skip
def test_a_flipped_byte_in_any_array_of_any_store_is_refused(tmp_path, capsys, reference, kind):
    """A byte flipped in any coordinate, map array, text, scalar or attribute of a store of
    any kind is refused by open_store and by hmspipe info (issue: the coordinates and map
    arrays had no checksum; 5 flips of 5 read without complaint)."""
    store = _stores(tmp_path, reference)[kind]
    info = json.loads(_info_json(store, capsys))
    assert info["verified"]["digest"] and info["verified"]["chunks"] >= info["verified"]["arrays"]
    places = list(_places(store))
    assert len(places) >= 3
    for what, at in places:
        bad = tmp_path / "bad.h5"
        blob = bytearray(store.read_bytes())
        blob[at] ^= 0x5A
        bad.write_bytes(bytes(blob))
        with pytest.raises(StoreError, match="damaged|not a readable"):
            open_store(bad)
        assert main(["info", str(bad)]) == 2, what
        capsys.readouterr()


def _info_json(store, capsys) -> str:
    capsys.readouterr()
    assert main(["info", str(store), "--json"]) == 0
    return capsys.readouterr().out


def test_a_damaged_journal_frame_costs_its_case_only_and_says_so(tmp_path, monkeypatch,
                                                                 capsys, reference):  # fmt: skip
    """A byte flipped in frame 5 of 10: that case is computed again and the others are kept
    (issue: frames 5 to the end were dropped without a word); a damaged header is called
    damaged, not 'a different scene'."""
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    with monkeypatch.context() as m:
        stop_after(m, 10)
        assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 130
    capsys.readouterr()
    store.unlink()  # the file is rebuilt from the journal: only the journal says what is done
    jp = journal_path(store)
    blob = bytearray(jp.read_bytes())
    starts = [i for i in range(len(blob)) if blob.startswith(b"\xa5HMS", i)]
    assert len(starts) == 10
    blob[starts[5] + 40] ^= 0x01
    jp.write_bytes(bytes(blob))
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep

    summary = run_sweep(load_scene(scene), store, resume=True, quiet=True)
    err = capsys.readouterr().err
    assert "damaged" in err and "computed again" in err
    assert summary["computed"] == 24 - 9
    values_equal(reference["sweep"], open_store(store))
    # a damaged header
    with monkeypatch.context() as m:
        stop_after(m, 3)
        assert main(["sweep", str(scene), "-o", str(tmp_path / "h.h5"), "--workers", "1",
                     "--quiet"]) == 130  # fmt: skip
    capsys.readouterr()
    jp = journal_path(tmp_path / "h.h5")
    blob = bytearray(jp.read_bytes())
    blob[30] ^= 0x01
    jp.write_bytes(bytes(blob))
    err = one_line_exit_2(main, ["sweep", str(scene), "-o", str(tmp_path / "h.h5"), "--resume"],
                          capsys)  # fmt: skip
    assert "header is damaged" in err and "different scene" not in err


# ------------------------------------------------------------- hostile input

BOMB = "".join(f"{c}: &{c} [" + ", ".join([f"*{p}"] * 9 if p else ['"x"'] * 9) + "]\n"
               for p, c in zip(["", *"abcdefgh"], "abcdefghi", strict=True))  # fmt: skip
HOSTILE = {
    "an axis of 10^11 points": (["sweep", "{scene:U: 0:14:100000000000}"], "sweep.U"),
    "the same through --set": (["sweep", "{scene:U: [1]}", "--set",
                                "sweep.U=0:14:100000000000"], "--set sweep.U"),
    "a map of 10^11 points": (["stability", "--beta", "0.01:0.3:100000000000"], "--beta"),
    "a map of 10^7 points": (["stability", "--beta", "0.01:0.3:10000000"], "--beta"),
    "a continuation with a count": (["continue", "--U", "6:16:100000000000"], "--U"),
    "an alias bomb": (["sweep", "{raw:" + BOMB + "sweep: {U: [1]}\n}"], "aliases"),
    "a list nested 5000 deep": (["sweep", "{raw:sweep: {U: " + "[" * 5000 + "1" + "]" * 5000
                                 + "}\n}"], "nested deeper"),
    "U = 1e308": (["sweep", "{scene:U: [1.0e+308]}"], "0 <= U <= 1000"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_input_is_refused_from_its_size_before_anything_is_built(tmp_path, capsys, case):
    """Each is one line with exit 2, and the memory used to refuse it stays small: the size
    of a scene is known from its axes' counts and from its YAML events before anything is
    built (issue: MemoryError, 2 GB in 3 s, a 3,000-line RecursionError, runs that ran on)."""
    args, piece = HOSTILE[case]
    cmd = []
    for a in args:
        if a.startswith("{scene:"):
            a = str(write(tmp_path, "sweep:\n  " + a[len("{scene:") : -1] + "\n"))
        elif a.startswith("{raw:"):
            a = str(write(tmp_path, a[len("{raw:") : -1]))
        cmd.append(a)
    tracemalloc.start()
    try:
        err = one_line_exit_2(main, cmd + ["-o", str(tmp_path / "x.h5")], capsys)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert piece in err and len(err) < 300
    assert peak < 50 * 2**20, peak  # a 10^7-point axis alone is 80 MB of floats
    assert not (tmp_path / "x.h5").exists()


def test_scheduler_addresses_that_lead_nowhere_are_one_line(tmp_path, capsys, monkeypatch):
    """A port that speaks HTTP is given up on after the connect timeout (shortened here; the
    same thread and deadline as the 10 s one), malformed or foreign addresses at once, and
    an empty one is not a silent local run."""
    import http.server
    import threading

    from hmspipe import runner

    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 1.0)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    try:
        for address, piece in ((f"tcp://127.0.0.1:{server.server_port}", "no Dask scheduler"),
                               ("::::", "not an address"), ("udp://127.0.0.1:1", "protocol"),
                               ("inproc://nothing", "inproc"), ("", "give the scheduler"),
                               ("tcp://127.0.0.1:99999", "not an address")):  # fmt: skip
            err = one_line_exit_2(main, ["sweep", str(scene), "-o", str(store), "--scheduler",
                                         address], capsys)  # fmt: skip
            assert piece in err, err
            assert not store.exists()
    finally:
        server.shutdown()


def test_names_paths_and_worker_counts_out_of_reach_are_one_line(tmp_path, capsys, monkeypatch):
    scene = write(tmp_path, SCENE)
    for cmd in (["sweep", str(scene)], ["stability", "--beta", "0.142"]):
        err = one_line_exit_2(main, cmd + ["-o", str(tmp_path / ("x" * 300 + ".h5"))], capsys)
        assert "too long" in err
        deep = tmp_path.joinpath(*["d" * 200] * 25) / "s.h5"
        err = one_line_exit_2(main, cmd + ["-o", str(deep)], capsys)
        assert "too long" in err and len(err) < 300
    for n in ("99999999999999999999", str(cli.MAX_WORKERS + 1)):
        err = one_line_exit_2(main, ["sweep", str(scene), "--workers", n], capsys)
        assert "--workers" in err
    # worker processes that cannot be started (a process limit): one line, not a traceback
    # per worker and a hang
    import multiprocessing.popen_fork

    def no_fork(self, process_obj):
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(multiprocessing.popen_fork.Popen, "_launch", no_fork)
    err = one_line_exit_2(main, ["sweep", str(scene), "-o", str(tmp_path / "w.h5"), "--workers",
                                 "2", "--quiet"], capsys)  # fmt: skip
    assert "cannot start the worker processes" in err


# ------------------------------------------------------------- signals


@pytest.mark.parametrize("sig, moment", [(signal.SIGTERM, 0.15), (signal.SIGTERM, 0.6),
                                         (signal.SIGINT, 0.3), (signal.SIGINT, 2.3),
                                         (signal.SIGTERM, 2.3)])  # fmt: skip
def test_a_signal_at_any_moment_is_its_exit_code_and_one_line(tmp_path, sig, moment):
    """From the imports to the last case: 143 for SIGTERM, 130 for Ctrl-C, the last line
    saying so (issue: -15 with no word in the first 1.6 s; one SIGINT at 2.3 s ignored and
    the run finished with 0)."""
    scene = write(tmp_path, SLOW)
    # no program can handle a signal before its interpreter runs it: the earliest moment is
    # kept past twice a bare interpreter's start-up on this machine now (under load it may
    # exceed 0.15 s)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    moment = max(moment, 2.0 * (time.perf_counter() - t))
    proc = subprocess.Popen(sweep_cmd(scene, tmp_path / "s.h5", "--workers", "1"),
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(moment)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    word = "Terminated." if sig == signal.SIGTERM else "Interrupted."
    assert proc.returncode == (143 if sig == signal.SIGTERM else 130), err
    assert err.strip().splitlines()[-1] == word and "Traceback" not in err


def test_a_signal_after_the_results_are_written_is_its_exit_code():
    """Once a command's results are written, a signal ends it at once with its code and a
    line (issue: SIGINT after the run had finished exited -2)."""
    code = (
        "from hmspipe import signals; signals.install(); signals.finish_on_signal(); "
        "import os, signal, time; os.kill(os.getpid(), signal.SIGINT); time.sleep(30)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)  # fmt: skip
    assert res.returncode == 130 and res.stderr.strip() == "Interrupted."


def test_an_interrupt_that_passed_through_generated_code_is_still_130(tmp_path):
    """Run as `python -m`, CPython ends a process by SIGINT (status -2) once a
    KeyboardInterrupt has left code run by exec() (numba's and the dataclasses' generated
    functions), even when the program handled it and returns 130: main() keeps its word
    (issue: a sweep interrupted at 2.3 s said "Interrupted." and ended -2)."""
    (tmp_path / "interrupted_in_exec.py").write_text(
        "import sys\n"
        "from hmspipe import cli\n"
        "def run(argv):\n"
        "    try:\n"
        "        exec('raise KeyboardInterrupt')\n"
        "    except KeyboardInterrupt:\n"
        "        return 130\n"
        "cli._run = run\n"
        "sys.exit(cli.main())\n"
    )
    res = subprocess.run([sys.executable, "-m", "interrupted_in_exec"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 130, res.stderr


# ------------------------------------------------------------- words and what is missing


def test_what_the_summaries_and_stores_say_is_what_happened(tmp_path, monkeypatch, capsys):
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    with monkeypatch.context() as m:
        stop_after(m, 5)
        assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "(5 computed in this run)" in err and "incomplete" in err
    assert main(["sweep", str(scene), "-o", str(store), "--resume", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "(19 computed in this run)" in out
    assert not list(tmp_path.glob(".*.lock")), "the lock file is removed with the lock"
    ds = open_store(store)
    assert ds.modes_used.dtype.kind == "i" and ds.multiplicity.dtype.kind == "i"
    assert ds.stiff_switch.dtype == bool
    err = one_line_exit_2(main, ["simulate", "--U", "abc"], capsys)
    assert "'abc' is not a number" in err and "out of range" not in err
    assert main(["simulate", "--help"]) == 0
    assert "N + 2 and N + 4" in capsys.readouterr().out
    assert main(["simulate", "--U", "8", "--modes", "2", "-o", str(tmp_path / "c.h5")]) == 0
    capsys.readouterr()
    assert open_store(tmp_path / "c.h5").modes_used.dtype.kind == "i"
    # a map converged by a target reports U_cr's estimate as the target measures it
    target = write(tmp_path, "numerics: {target: 1.0e-4}\nsweep: {P: [0, 40]}\n"
                   "outputs: [linear_ucr]\n", "map.yaml")  # fmt: skip
    assert main(["sweep", str(target), "-o", str(tmp_path / "m.h5"), "--workers", "1",
                 "--quiet"]) == 0  # fmt: skip
    line = capsys.readouterr().out.splitlines()[-1]
    assert "relative; the tail of the target's N" in line and float(line.split()[-1]) <= 1e-4
    m = open_store(tmp_path / "m.h5")
    assert np.all(m.U_cr_truncation.values <= 1e-4 * np.abs(m.U_cr.values))


def test_the_argand_branches_stay_in_the_upper_half_plane():
    """Each branch is an eigenvalue at its U with Im(Omega) >= 0 (issue: mode 1 of the graded
    pipe at P = 40 reached -36.46 - 9.59i at U = 12, where docs/STORE.md promises the upper
    half plane)."""
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.stability import LinearStability

    ls = LinearStability(Pipe(), Field(P=40.0), Pattern(5.0), Numerics())
    U = np.linspace(0.0, 30.0, 121)
    loci = ls.loci(U)
    assert loci.imag.min() >= 0.0
    for i in range(0, U.size, 10):
        eig = ls.eigenvalues(U[i])[0]
        assert np.min(np.abs(loci[i][:, None] - eig[None, :]), axis=1).max() < 1e-9


def test_info_says_what_a_store_holds_and_verifies_it(tmp_path, monkeypatch, capsys, reference):
    assert main(["info", str(reference["sweep_path"])]) == 0
    out = capsys.readouterr().out
    assert "sweep store" in out and "24 of 24 done" in out and "periodic" in out
    assert "verified" in out and "digest" in out and "matches" in out and "hmspipe 0.1" in out
    scene = write(tmp_path, SCENE)
    store = tmp_path / "s.h5"
    with monkeypatch.context() as m:
        stop_after(m, 4)
        assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 130
    capsys.readouterr()
    info = json.loads(_info_json(store, capsys))
    assert info["done"] == 4 and info["journal"]["cases"] == 4
    assert main(["-V"]) == 0 and "version" in capsys.readouterr().out
    one_line_exit_2(main, ["info", str(scene)], capsys)


def test_long_commands_show_their_progress_on_a_terminal(tmp_path):
    """simulate with its truncation runs (N, N + 2, N + 4) and continue report as they go
    (issue: tens of seconds without a word), on stderr, when it is a terminal."""
    import pty

    for cmd in (["simulate", "--U", "7", "--modes", "2"],):
        lead, follow = pty.openpty()
        proc = subprocess.Popen([sys.executable, "-m", "hmspipe.cli", *cmd], stderr=follow,
                                stdout=subprocess.PIPE, cwd=tmp_path)  # fmt: skip
        os.close(follow)
        seen = b""
        while True:
            try:
                chunk = os.read(lead, 4096)
            except OSError:
                break
            if not chunk:
                break
            seen += chunk
        proc.wait(timeout=120)
        os.close(lead)
        assert proc.returncode == 0
        assert b"N = 2" in seen and b"N = 4" in seen and b"N = 6" in seen, seen


def test_the_warm_started_motion_sweep_settles_at_u_12_125(tmp_path):
    """configs/motion.yaml swept up from U = 12: the cycle at 12.125 has a bump 0.26 deg deep
    and settled from the default start but not from its warm start (not_settled at
    tau = 2000, no motion class). It must settle, with the default start's figures."""
    from hmspipe import runner
    from hmspipe.config import parse_scene

    text = (Path(__file__).resolve().parents[1] / "configs" / "motion.yaml").read_text()
    text = text.replace("U: 12:16:33", "U: [12.0, 12.125]").replace("both", "up")
    text = text.replace("truncation: false}", "truncation: false, t_max: 300.0}")
    config = parse_scene(text, "motion.yaml").config
    warm = runner.steady_result(config, {"U": 12.0}).warm_start(1.0)
    cold = runner.steady_result(config, {"U": 12.125})
    res = runner.steady_result(config, {"U": 12.125}, initial=warm)
    assert cold.status == res.status == "periodic" and res.multiplicity == cold.multiplicity == 3
    assert res.theta_tip_max_deg == pytest.approx(cold.theta_tip_max_deg, rel=1e-6)
    assert res.period == pytest.approx(cold.period, rel=1e-6)


def test_a_pool_broken_before_any_future_says_so_is_renewed_not_a_traceback():
    """A worker that dies between two submissions breaks the pool before any running future
    reports it: the next submit raises BrokenProcessPool. That task goes back to the queue
    and the pool is renewed, as for a lost task (the kill matrix's worker kill after three
    cases exited 1 with a traceback)."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from hmspipe.runner.run import _run_pooled

    class BreaksOnce:
        in_flight = 2

        def __init__(self):
            self.submitted, self.renewed = 0, 0

        def start(self):
            return self

        def renew(self):
            self.renewed += 1

        def scheduler_lost(self):
            return False

        def submit(self, fn, config, task, outputs, stability_only):
            self.submitted += 1
            if self.submitted == 2:
                raise BrokenProcessPool("a child process terminated abruptly")
            done = Future()
            done.set_result([task])
            return done

    class Scene:
        config, outputs, stability_only = {}, (), False

    pool, got = BreaksOnce(), []
    lost = _run_pooled(Scene, pool, iter(["a", "b", "c"]), got.extend)
    assert sorted(got) == ["a", "b", "c"] and lost == [] and pool.renewed == 1


def test_the_lines_u_cr_over_a_pool_that_loses_a_worker_are_computed_again():
    """Pool.results (the lines' linear U_cr of a sweep) reruns the jobs of a broken pool on a
    renewed one instead of raising BrokenProcessPool as a traceback."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from hmspipe.runner.pool import Pool

    class Flaky:
        def __init__(self):
            self.calls = 0

        def submit(self, fn, *args):
            self.calls += 1
            f = Future()
            if self.calls == 2:
                f.set_exception(BrokenProcessPool("a process was terminated abruptly"))
            elif self.calls == 3:
                raise BrokenProcessPool("the pool is not usable anymore")
            else:
                f.set_result(fn(*args))
            return f

    pool, executor = Pool(workers=1), Flaky()
    renewed = []
    pool.start = lambda: executor
    pool.renew = lambda: renewed.append(1)
    assert pool.results(lambda x: x * x, [(1,), (2,), (3,), (4,)]) == [1, 4, 9, 16]
    assert renewed == [1]


def test_a_store_whose_layout_another_version_wrote_is_not_resumed(tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    """A map started by a version that stored fewer variables (here: one crossing series
    instead of three) is another computation: --resume refuses it in one line instead of
    completing it with records that lack what this version writes."""
    from hmspipe import schema

    scene = write(tmp_path, "name: map\nnumerics: {modes: 4, truncation: false}\n"
                            "sweep:\n  beta: 0.1:0.3:5\noutputs: [linear_ucr]\n")  # fmt: skip
    store = tmp_path / "map.h5"
    full = schema.linear_series
    monkeypatch.setattr(schema, "linear_series", lambda: full()[:1])
    assert main(["sweep", str(scene), "-o", str(store), "--quiet"]) == 0
    before = store.read_bytes()
    monkeypatch.setattr(schema, "linear_series", full)
    capsys.readouterr()
    assert main(["sweep", str(scene), "-o", str(store), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "different scene" in err and str(store) in err
    assert store.read_bytes() == before
