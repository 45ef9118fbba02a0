"""The kill matrix: every way a sweep can be cut, and that --resume always finishes it exactly.

    python scripts/kill_matrix.py [--moments 10] [--seed 1]

For `--workers 1`, `--workers 2`, a Dask LocalCluster (`--scheduler`) and a stability-only
scene on 2 workers, the real command runs in a subprocess and is cut: the parent SIGKILLed at
`--moments` random moments (a random number of finished cases), one worker SIGKILLed, SIGTERM
and SIGINT. Then come the cuts that are not kills: a Dask scheduler (a process of its own)
SIGKILLed under the sweep, resumed on the local pool; the parent SIGKILLed and the sweep
resumed with its axes in the other order; the disk filled under the sweep (a small tmpfs as
root, else ENOSPC injected, tests/faults.py), resumed once it is freed. Each time `--resume`
runs it to the end, and the store must equal an uninterrupted run (numeric variables bit for
bit, wall times excepted) with no case computed twice (the resume computes exactly the cases
the cut run had not journaled). One line per run; exit 1 if any fails.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCENE = """\
name: kill-matrix
numerics: {modes: 3, rtol: 1.0e-7, truncation: false}
sweep: {U: 5:13:16, P: [0, 40]}
outputs: [envelope, traces]
"""
REORDERED = SCENE.replace("{U: 5:13:16, P: [0, 40]}", "{P: [0, 40], U: 5:13:16}")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
MAP = """\
name: kill-matrix-map
numerics: {modes: 4, truncation: false}
sweep: {beta: 0.05:0.3:40, P: 0:40:12}
outputs: [linear_ucr]
"""


def children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def equal(a, b) -> str:
    if set(a.data_vars) != set(b.data_vars):
        return "variables differ"
    for k in a.data_vars:
        if k == "wall_s":
            continue
        x, y = a[k].values, b[k].values
        ok = (np.array_equal(x, y, equal_nan=True) if x.dtype.kind in "fc"
              else np.array_equal(x.astype(str), y.astype(str)))  # fmt: skip
        if not ok:
            return f"{k} differs"
    return ""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moments", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", choices=("all", "kills", "faults"), default="all",
                    help="the kills and signals, the other faults, or both")  # fmt: skip
    a = ap.parse_args()
    rng = random.Random(a.seed)
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep
    from hmspipe.store import journal_path, open_store, read_journal

    work = Path(tempfile.mkdtemp(prefix="kill-matrix-"))
    scenes = {"sweep": work / "sweep.yaml", "map": work / "map.yaml"}
    scenes["sweep"].write_text(SCENE)
    scenes["map"].write_text(MAP)
    refs = {}
    for name, path in scenes.items():
        run_sweep(load_scene(path), work / f"ref-{name}.h5", workers=1, quiet=True)
        refs[name] = open_store(work / f"ref-{name}.h5")
    cluster = None
    try:
        import distributed

        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                           host="127.0.0.1", dashboard_address=None)  # fmt: skip
        client = distributed.Client(cluster)
    except ImportError:
        print("dask: not installed, its rows are skipped")
    setups = [("workers 1", "sweep", ["--workers", "1"]), ("workers 2", "sweep",
              ["--workers", "2"]), ("map, workers 2", "map", ["--workers", "2"])]  # fmt: skip
    if cluster is not None:
        setups.append(("dask", "sweep", ["--scheduler", cluster.scheduler_address]))
    failures = n = 0
    if a.only == "faults":
        setups = []
    for label, kind, extra in setups:
        total = int(np.prod([len(v) for v in load_scene(scenes[kind]).axes.values()]))
        cuts = [("parent SIGKILL", rng.randint(1, total - 2)) for _ in range(a.moments)]
        cuts += [("worker SIGKILL", 3), ("SIGTERM", 3), ("SIGINT", 3)]
        for cut, after in cuts:
            n += 1
            store = work / f"{kind}-{n}.h5"
            cmd = [sys.executable, "-m", "hmspipe.cli", "sweep", str(scenes[kind]), "-o",
                   str(store), "--quiet", *extra]  # fmt: skip
            proc = subprocess.Popen(cmd, cwd=work, start_new_session=True,
                                    stderr=subprocess.DEVNULL)  # fmt: skip
            t0 = time.time()
            while time.time() - t0 < 300 and proc.poll() is None:
                if journal_path(store).exists() and len(read_journal(store, None)) >= after:
                    break
                time.sleep(0.01)
            if proc.poll() is not None:
                print(f"{label:16s} {cut:15s} after {after:3d}: finished before the cut (skip)")
                continue
            if cut == "parent SIGKILL":
                os.kill(proc.pid, signal.SIGKILL)
            elif cut == "worker SIGKILL":
                victims = children(proc.pid)
                if label == "dask":
                    victims = list(client.run(os.getpid).values())
                if victims:
                    os.kill(victims[-1], signal.SIGKILL)
            else:
                proc.send_signal(signal.SIGTERM if cut == "SIGTERM" else signal.SIGINT)
            code = proc.wait(timeout=600)
            kept = len(read_journal(store, None)) if journal_path(store).exists() else total
            resumed = run_sweep(load_scene(scenes[kind]), store, resume=True, quiet=True,
                                workers=1 if label == "workers 1" else 2,
                                scheduler=cluster.scheduler_address if label == "dask"
                                else None)  # fmt: skip
            bad = equal(refs[kind], open_store(store))
            twice = resumed["computed"] != total - kept
            # a lost worker is rerun (the cut run finishes); a signal is its exit code
            expected = {"parent SIGKILL": -9, "worker SIGKILL": 0, "SIGTERM": 143,
                        "SIGINT": 130}[cut]  # fmt: skip
            if code != expected and not bad:
                bad = f"exit {code}, not {expected}"
            ok = not bad and not twice
            failures += not ok
            print(f"{label:16s} {cut:15s} after {after:3d}: exit {code:4d}, kept {kept:3d}/"
                  f"{total}, resume computed {resumed['computed']:3d}: "
                  f"{'ok' if ok else 'FAIL ' + (bad or 'a case computed twice')}")  # fmt: skip
    if cluster is not None:
        client.close()
        cluster.close()
    faults = [("dask scheduler", _scheduler_killed), ("reordered scene", _reordered),
              ("disk full", _disk_full)] if a.only != "kills" else []  # fmt: skip
    for label, run in faults:
        for _ in range(max(1, a.moments // 5)):
            n += 1
            total = int(np.prod([len(v) for v in load_scene(scenes["sweep"]).axes.values()]))
            after = rng.randint(1, total // 2)
            try:
                line, ok = run(work, scenes["sweep"], refs["sweep"], n, after)
            except Skip as exc:
                print(f"{label:16s} {'':15s} after {after:3d}: skipped ({exc})")
                continue
            failures += not ok
            print(f"{label:16s} {line}")
    print(f"{n} runs, {failures} failed")
    return 1 if failures else 0


class Skip(Exception):
    """A cut this machine cannot make (no Dask, no way to fill a disk)."""


def _wait(store, after, proc):
    from hmspipe.store import journal_path, read_journal

    t0 = time.time()
    while time.time() - t0 < 300 and proc.poll() is None:
        if journal_path(store).exists() and len(read_journal(store, None)) >= after:
            return True
        time.sleep(0.01)
    return proc.poll() is None


def _finish(store, scene, ref, after, code, total, env=None, resume_scene=None):
    """Resume (in a subprocess, as a user would) and compare with the uninterrupted run."""
    from hmspipe.store import journal_path, open_store, read_journal

    kept = len(read_journal(store, None)) if journal_path(store).exists() else total
    res = subprocess.run([sys.executable, "-m", "hmspipe.cli", "sweep", str(resume_scene or scene),
                          "-o", str(store), "--resume", "--workers", "2"], capture_output=True,
                         text=True, env=env)  # fmt: skip
    computed = _computed(res.stdout)
    bad = "" if res.returncode == 0 else f"resume exit {res.returncode}"
    bad = bad or equal(ref, open_store(store))
    twice = computed != total - kept
    ok = not bad and not twice
    verdict = "ok" if ok else "FAIL " + (bad or "a case computed twice")
    line = (f"{'':15s} after {after:3d}: exit {code:4d}, kept {kept:3d}/{total}, resume computed "
            f"{computed:3d}: {verdict}")  # fmt: skip
    return line, ok


def _computed(summary: str) -> int:
    import re

    m = re.search(r"\((\d+) computed in this run\)", summary)
    return int(m.group(1)) if m else -1


def _total(scene) -> int:
    from hmspipe.config import load_scene

    return int(np.prod([len(v) for v in load_scene(scene).axes.values()]))


def _scheduler_killed(work, scene, ref, n, after):
    try:
        from faults import Scheduler
    except ImportError as exc:
        raise Skip(str(exc)) from None
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise Skip("dask is not installed") from None
    store = work / f"sched-{n}.h5"
    cluster = Scheduler(work)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "hmspipe.cli", "sweep", str(scene), "-o",
                                 str(store), "--quiet", "--scheduler", cluster.address],
                                stderr=subprocess.DEVNULL)  # fmt: skip
        if not _wait(store, after, proc):
            raise Skip("finished before the cut")
        cluster.kill_scheduler()
        code = proc.wait(timeout=600)
    finally:
        cluster.close()
    return _finish(store, scene, ref, after, code, _total(scene))


def _reordered(work, scene, ref, n, after):
    other = work / "reordered.yaml"
    other.write_text(REORDERED)
    store = work / f"reordered-{n}.h5"
    proc = subprocess.Popen([sys.executable, "-m", "hmspipe.cli", "sweep", str(scene), "-o",
                             str(store), "--quiet", "--workers", "2"], start_new_session=True,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    if not _wait(store, after, proc):
        raise Skip("finished before the cut")
    os.killpg(proc.pid, signal.SIGKILL)
    code = proc.wait(timeout=600)
    return _finish(store, scene, ref, after, code, _total(scene), resume_scene=other)


def _disk_full(work, scene, ref, n, after):
    from faults import small_disk

    with small_disk(work, "4m") as disk:
        if disk is None:
            raise Skip("no small file system and no C compiler")
        store = disk.folder / f"full-{n}.h5"
        proc = subprocess.Popen([sys.executable, "-m", "hmspipe.cli", "sweep", str(scene), "-o",
                                 str(store), "--quiet", "--workers", "2"], env=disk.env,
                                stderr=subprocess.DEVNULL)  # fmt: skip
        if not _wait(store, after, proc):
            raise Skip("finished before the cut")
        disk.fill()
        code = proc.wait(timeout=600)
        disk.free()
        line, ok = _finish(store, scene, ref, after, code, _total(scene), env=disk.env)
        return line.replace("exit", f"({disk.mode}) exit", 1), ok and code == 3


if __name__ == "__main__":
    sys.exit(main())
