"""bmh study / calibrate as processes: SIGKILL + resume, no orphans, Dask for real."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import bmh.study
from bmh.study import make_executor
from bmh.study.study import run_study

SRC = str(Path(bmh.study.__file__).resolve().parents[2])
STUDY = """
[study]
name = "resume"
seed = 11
[base]
model = "bmh50m"
environment = "jari"
[[factors]]
path = "joints.t3.damping_a"
range = [1.0, 4.0]
unit = "N*m*s/rad"
[[factors]]
path = "joints.l3_l4.damping_a"
range = [1.0, 4.0]
unit = "N*m*s/rad"
scale = "log"
[design]
method = "lhs"
runs = {runs}
[responses]
keep = ["torso_max_rotation_deg.TS1", "events.max_head_retraction_s"]
[report]
best = 0
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _bmh(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "import sys; from bmh.cli.main import main; sys.exit(main())", *args],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _journal_runs(path: Path) -> int:
    try:
        return max(0, path.read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


def _wait_for_runs(path: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while _journal_runs(path) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "no progress"
        time.sleep(0.01)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigkill_mid_study_then_rerun_resumes_only_missing_runs(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(runs=60))
    out = tmp_path / "out"
    journal = out / "journal.jsonl"
    p = _bmh("study", str(f), "--out", str(out), "--serial")
    _wait_for_runs(journal, 10, p)
    p.send_signal(signal.SIGKILL)
    p.communicate()
    # ... and as if it had been killed while writing a line
    data = journal.read_bytes()
    journal.write_bytes(data + b'{"run": 99, "status": "o')
    before = _journal_runs(journal)
    assert 10 <= before < 60
    p = _bmh("study", str(f), "--out", str(out), "--serial")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert f"resuming: {before} of 60 runs are in the journal" in err
    recs = [json.loads(x) for x in journal.read_text().splitlines()[1:]]
    assert sorted(r["run"] for r in recs) == list(range(60))  # none lost, none twice
    resumed = pd.read_parquet(out / "runs.parquet")
    fresh = run_study(f, tmp_path / "fresh", report=False)
    pd.testing.assert_frame_equal(resumed, fresh, check_exact=True)


def test_sigkill_leaves_no_worker_processes(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(runs=400))
    out = tmp_path / "out"
    p = _bmh("study", str(f), "--out", str(out), "--workers", "2")
    _wait_for_runs(out / "journal.jsonl", 1, p)
    kids = _children(p.pid)
    assert len(kids) >= 2, kids  # two workers (+ the resource tracker)
    p.send_signal(signal.SIGKILL)
    p.communicate()
    t0 = time.monotonic()
    while any(_alive(k) for k in kids) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [k for k in kids if _alive(k)], "orphaned worker processes survive their parent"
    # the killed run's lock is stale: the next run takes it over, saying so
    from bmh.study.journal import FolderLock

    assert json.loads((out / ".bmh.lock").read_text())["pid"] == p.pid
    msgs: list[str] = []
    FolderLock(out, notify=msgs.append).acquire().release()
    assert len(msgs) == 1 and f"left by process {p.pid}" in msgs[0]


@pytest.mark.slow
def test_killed_worker_message_says_rerun_resumes(tmp_path):
    import threading

    from bmh.errors import BmhError

    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(runs=120))
    out = tmp_path / "out"
    with make_executor("process", 2) as ex:
        def killer():  # a worker dies once the study has started
            while _journal_runs(out / "journal.jsonl") < 2:
                time.sleep(0.01)
            os.kill(next(iter(ex._processes)), signal.SIGKILL)

        threading.Thread(target=killer, daemon=True).start()
        with pytest.raises(BmhError, match=r"a worker process died .* run the same command again to resume"):
            run_study(f, out, executor=ex, report=False)
    n = _journal_runs(out / "journal.jsonl")
    assert 2 <= n < 120
    with make_executor("process", 2) as ex:
        df = run_study(f, out, executor=ex, report=False)  # resumes
    assert len(df) == 120 and (df["status"] == "ok").all()
    recs = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()[1:]]
    assert sorted(r["run"] for r in recs) == list(range(120))


def test_dask_local_cluster_gives_the_process_pool_table(tmp_path):
    distributed = pytest.importorskip("distributed", reason="needs distributed (dask[distributed], test extra)")
    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(runs=8))
    with make_executor("process", 2) as ex:
        local = run_study(f, tmp_path / "local", executor=ex, report=False)
    old = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = SRC + os.pathsep + old  # the workers import bmh
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            with make_executor("dask", address=cluster.scheduler_address) as ex:
                dask = run_study(f, tmp_path / "dask", executor=ex, report=False)
    finally:
        os.environ["PYTHONPATH"] = old
    pd.testing.assert_frame_equal(local, dask, check_exact=True)


@pytest.mark.slow
def test_dask_worker_killed_mid_study_loses_and_duplicates_nothing(tmp_path):
    """A Dask worker process killed mid-study: the scheduler re-runs its tasks on the other
    worker (or the runs are recorded failed); every run is in the table exactly once."""
    import threading

    distributed = pytest.importorskip("distributed", reason="needs distributed (dask[distributed], test extra)")
    f = tmp_path / "s.toml"
    f.write_text(STUDY.format(runs=80))
    out = tmp_path / "out"
    old = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = SRC + os.pathsep + old
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            with make_executor("dask", address=cluster.scheduler_address) as ex:
                pids = [pid for pid in ex._client.run(os.getpid).values()]

                def killer():
                    while _journal_runs(out / "journal.jsonl") < 4:
                        time.sleep(0.01)
                    os.kill(pids[0], signal.SIGKILL)

                th = threading.Thread(target=killer, daemon=True)
                th.start()
                df = run_study(f, out, executor=ex, report=False)
                th.join(timeout=5)
                assert not th.is_alive() and not _alive(pids[0])  # the worker was killed mid-study
    finally:
        os.environ["PYTHONPATH"] = old
    assert list(df["run"]) == list(range(80))
    recs = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()[1:]]
    assert sorted(r["run"] for r in recs) == list(range(80))
    ok = df["status"] == "ok"
    assert (df[~ok]["error"].str.contains("Dask worker died")).all()
    ref = run_study(f, tmp_path / "ref", report=False)
    pd.testing.assert_frame_equal(df[ok].reset_index(drop=True), ref[ok].reset_index(drop=True), check_exact=True)
