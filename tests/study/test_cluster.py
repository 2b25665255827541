"""Studies on Dask: same table as serial, survives a killed worker, resumes after a killed command,
runs on a cluster started by `dask scheduler` / `dask worker`, and listens on loopback only."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

from robot_containment.errors import DiscreteTimeWarning
from robot_containment.study.runner import run_study

from .helpers import descendants, grid_study, is_loopback, listening_addresses, start, worker_processes, write_study

pytestmark = pytest.mark.slow

TIMEOUT_S = 120.0


def wait_for(condition, timeout_s: float = TIMEOUT_S, what: str = "condition"):
    """Poll `condition()` every 50 ms until it returns something truthy."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def alive(pid: int) -> bool:
    """Whether process `pid` still runs (a zombie counts as gone)."""
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def stored_points(out: Path) -> list[Path]:
    folder = out / "points"
    return sorted(p for p in folder.glob("*.json")) if folder.is_dir() else []


def test_two_worker_local_cluster_gives_the_serial_table_bit_for_bit(tmp_path: Path) -> None:
    # 4 grid points (2 of them fail at run time: dt = 0.05 s diverges at t = 0.1 s) + 2 random plants
    path = write_study(tmp_path, """
        combine = "separate"
        [overrides]
        duration = 0.1
        [grid]
        "follower.sigma" = [0.5, 2.0]
        dt = [0.001, 0.05]
        [draws]
        samples = 2
        seed = 3
        [draws.plant]
        mass_scale = { distribution = "uniform", center = 1.0, spread = 0.2, per = "link" }
        viscous_friction = { distribution = "uniform", low = 0.0, high = 0.05, per = "joint" }
        [draws.keys]
        "follower.lam" = { distribution = "uniform", low = 0.5, high = 1.5 }
        """)
    with pytest.warns(DiscreteTimeWarning, match=r"at a control period of 0.05 s the gains make the sampled loop (unstable|oscillatory)"):  # the checks of each run warn about the failing points
        serial = run_study(path, tmp_path / "serial", workers=0, figures=False)
        cluster = run_study(path, tmp_path / "cluster", workers=2, figures=False)
    assert cluster.dashboard and cluster.dashboard.startswith("http://127.0.0.1:")
    assert len(serial.table) == len(cluster.table) == 6
    failed = serial.table[serial.table["status"] == "failed"]
    assert list(failed["param:dt"]) == [0.05, 0.05]
    assert all("diverged" in e for e in failed["error"]), list(failed["error"])
    a, b = serial.table.drop(columns=["wall_time_s"]), cluster.table.drop(columns=["wall_time_s"])
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    numbers = a.select_dtypes("number").columns
    assert (a[numbers].to_numpy().tobytes() == b[numbers].to_numpy().tobytes()), "tables differ in some bit"
    # the stored table is the same as the returned one
    stored = pd.read_parquet(tmp_path / "cluster" / "results.parquet")
    pd.testing.assert_frame_equal(stored, cluster.table, check_exact=True)


def test_a_killed_worker_has_its_points_retried_and_the_study_completes(tmp_path: Path) -> None:
    # a point of 90 s of simulation takes about 4-7 s on this machine; with 2 workers 6 points remain when the first
    # is stored (at 30 s a CI run once stored all 8 before the poll saw the first: the test must not race the study)
    path = grid_study(tmp_path, points=8, duration=90.0)
    out = tmp_path / "out"
    proc = start(str(path), "--workers", "2", "--out", str(out), "--no-figures", cwd=tmp_path)
    try:
        workers = wait_for(lambda: len(worker_processes(proc.pid)) == 2 and worker_processes(proc.pid), what="2 workers")
        wait_for(lambda: len(stored_points(out)) >= 1, what="a first stored point")
        assert len(stored_points(out)) < 8, "the study finished before the worker could be killed; make the points longer"
        victim = workers[0]
        victim.send_signal(signal.SIGKILL)
        victim.wait(10)
        assert proc.wait(TIMEOUT_S) == 0, (tmp_path / "stderr.txt").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 8 and set(table["status"]) == {"ok"}, table[["point", "status", "error"]]
    assert sorted(table["param:follower.lam"]) == [0.5 + 0.25 * i for i in range(8)]


def test_a_killed_command_reruns_only_the_missing_points(tmp_path: Path) -> None:
    # a point of 60 s of simulation takes about 3-5 s on this machine: points remain when two are stored
    path = grid_study(tmp_path, points=8, duration=60.0)
    out = tmp_path / "out"
    proc = start(str(path), "--workers", "0", "--out", str(out), "--no-figures", cwd=tmp_path)
    try:
        wait_for(lambda: len(stored_points(out)) >= 2, what="two stored points")
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in stored_points(out)}
    assert 2 <= len(before) < 8
    assert not [p for p in (out / "points").iterdir() if p.name not in before], "a partial file was left behind"
    report = run_study(path, out, workers=0, figures=False)
    assert report.stored_before == len(before) and report.computed == 8 - len(before)
    for name, (data, mtime) in before.items():
        assert (out / "points" / name).read_bytes() == data and (out / "points" / name).stat().st_mtime_ns == mtime
    assert len(report.table) == 8 and set(report.table["status"]) == {"ok"}
    again = run_study(path, out, workers=0, figures=False)
    assert again.computed == 0 and again.stored_before == 8


def test_study_on_a_cluster_of_dask_scheduler_and_two_dask_workers(tmp_path: Path) -> None:
    dask = str(Path(sys.executable).parent / "dask")
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    log = open(tmp_path / "cluster.log", "w")
    started: list[subprocess.Popen] = []
    seen: set[int] = set()
    try:
        started.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                         "--scheduler-file", str(scheduler_file)], stdout=log, stderr=log, env=env))
        wait_for(lambda: scheduler_file.is_file() and scheduler_file.stat().st_size > 0, 60, "the scheduler file")
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            started.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                                             "--no-dashboard"], stdout=log, stderr=log, env=env))
        path = write_study(tmp_path, """
            [overrides]
            duration = 0.1
            [grid]
            "follower.sigma" = [0.5, 2.0]
            "follower.phi" = [0.5, 1.0]
            """)

        def note(executor) -> None:
            executor.client.wait_for_workers(2, timeout=60)
            seen.update(p.pid for s in started for p in [psutil.Process(s.pid), *descendants(s.pid)])
            assert len(executor.client.scheduler_info()["workers"]) == 2

        report = run_study(path, tmp_path / "out", scheduler=address, figures=False, on_executor=note)
        serial = run_study(path, tmp_path / "serial", workers=0, figures=False)
        assert report.computed == 4 and set(report.table["status"]) == {"ok"}
        pd.testing.assert_frame_equal(report.table.drop(columns=["wall_time_s"]),
                                      serial.table.drop(columns=["wall_time_s"]), check_exact=True)
    finally:
        for proc in reversed(started):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in started:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        log.close()
    assert len(seen) >= 5, seen  # scheduler, two nannies and their two worker processes
    wait_for(lambda: not [pid for pid in seen if alive(pid)], 30, "every started process to exit")


def test_a_default_local_study_listens_on_loopback_only_and_stops_cleanly(tmp_path: Path) -> None:
    # about 16 x 2 s of work for 2 workers: still running when its sockets are read (SIGTERM ends it)
    path = grid_study(tmp_path, points=16, duration=40.0)
    out = tmp_path / "out"
    proc = start(str(path), "--out", str(out), "--no-figures", cwd=tmp_path)  # default: one worker per core
    pids: list[int] = []
    try:
        wait_for(lambda: "dask dashboard: http://127.0.0.1:" in (tmp_path / "stderr.txt").read_text(), what="the dashboard line")
        wait_for(lambda: len(worker_processes(proc.pid)) == (os.cpu_count() or 1), what="the workers")
        wait_for(lambda: len(stored_points(out)) >= 1, what="a first stored point")
        def listening() -> list[tuple[int, str, int]]:
            return [(pid, address, port) for pid in [proc.pid, *(p.pid for p in descendants(proc.pid))]
                    for address, port in listening_addresses(pid)]

        snapshot: dict[str, list[tuple[int, str, int]]] = {}

        def all_listening() -> bool:
            """The workers and the sockets read together (a worker read apart from the sockets may
            have been replaced in between): the command and every worker listen."""
            workers = {w.pid for w in worker_processes(proc.pid)}
            snapshot["sockets"] = sockets = listening()
            listeners = {pid for pid, _, _ in sockets}
            return len(workers) == (os.cpu_count() or 1) and proc.pid in listeners and workers <= listeners

        # every worker opens its listening socket a little after it starts (later on a loaded machine);
        # scheduler + dashboard in the command, and every worker process listens too
        wait_for(all_listening, what="the command and every worker listening")
        assert proc.poll() is None, "the study finished before its sockets were read; make the points longer"
        pids = [proc.pid, *(p.pid for p in descendants(proc.pid))]
        sockets = snapshot["sockets"]
        dashboard_port = int((tmp_path / "stderr.txt").read_text().split("dask dashboard: http://127.0.0.1:")[1].split("/")[0])
        assert dashboard_port in {port for _, _, port in sockets}
        assert all(is_loopback(address) for _, address, _ in sockets), sockets
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
    err = (tmp_path / "stderr.txt").read_text()
    assert "interrupted:" in err and "rerun the same command" in err, err
    wait_for(lambda: not [p for p in pids[1:] if alive(p)], 30, "the workers to exit")
