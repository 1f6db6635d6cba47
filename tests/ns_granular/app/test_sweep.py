"""Sweep members are their full configuration: never reused for other settings, written
by the client, computed by one process at a time."""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from pathlib import Path

import pytest

from ns_granular.app.cluster import STALE_LOCK_S, MemberBusy, member_lock
from ns_granular.app.sweep import SweepConfig, run_sweep
from ns_granular.core.io import atomic_write_bytes, read_dataset, write_dataset
from ns_granular.core.validate import ParameterError


def test_a_member_is_its_whole_configuration() -> None:
    """The dimension, the coefficient set, the fidelity and every DSMC option enter a
    member's identity and name; a model without seeds has one member per point."""
    base = SweepConfig("dsmc", (0.9,), (1.2,))
    (m,) = base.members()
    identity = json.loads(m.identity)
    assert identity["dim"] == 2 and identity["coefficients"] == "granular"
    assert identity["options"]["window"] is None and identity["options"]["correct"] is False
    others = [
        SweepConfig("dsmc", (0.9,), (1.2,), dim=3),
        SweepConfig("dsmc", (0.9,), (1.2,), window=600.0),
        SweepConfig("dsmc", (0.9,), (1.2,), coefficients="bgk"),
        SweepConfig("dsmc", (0.9,), (1.2,), per_cell=20.0),
    ]
    names = {m.name} | {c.members()[0].name for c in others}
    assert len(names) == 5
    assert len(SweepConfig("newton", (0.9,), (1.2,), seeds=4).members()) == 1


def test_a_folder_of_other_settings_is_refused_naming_the_option(tmp_path: Path) -> None:
    """A sweep into a folder made in 2D with --dim 3 refuses, naming dim and the fix;
    beside=True adds its members beside the old ones, and each merge holds its own."""
    two = run_sweep(SweepConfig("paper", (0.9, 0.95), (1.2,)), tmp_path, scheduler="serial")
    three = SweepConfig("paper", (0.9, 0.95), (1.2,), dim=3)
    with pytest.raises(ParameterError, match=r"has dim 2, this sweep 3.*new \{?directory"):
        run_sweep(three, tmp_path, scheduler="serial")
    ds = run_sweep(three, tmp_path, scheduler="serial", beside=True)
    assert ds.attrs["dim"] == 3 and two.attrs["dim"] == 2
    assert float(ds["A_n_mean"][0, 0]) != float(two["A_n_mean"][0, 0])
    assert len(list((tmp_path / "members").glob("*.nc"))) == 4


def test_an_old_format_folder_is_refused(tmp_path: Path) -> None:
    run_sweep(SweepConfig("paper", (0.9,), (1.2,)), tmp_path, scheduler="serial")
    (path,) = (tmp_path / "members").glob("*.nc")
    ds = read_dataset(path).load()
    del ds.attrs["member_json"]
    path.unlink()
    write_dataset(ds, tmp_path / "members" / "paper_a0.9000_R1.2000_s0.nc")
    with pytest.raises(ParameterError, match="older member format"):
        run_sweep(SweepConfig("paper", (0.9,), (1.2,)), tmp_path, scheduler="serial")


def test_a_relative_directory_is_the_callers(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    run_sweep(SweepConfig("wnl", (0.9,), (1.2,)), "rel", scheduler="serial")
    assert len(list((tmp_path / "rel" / "members").glob("wnl_*.nc"))) == 1


def test_deterministic_members_merge_to_value_and_bound(tmp_path: Path) -> None:
    """Newton's grid errors are bounds, merged as <key>_error (not averaged as
    standard errors); a DSMC sweep keeps <key>_sem."""
    ds = run_sweep(SweepConfig("newton", (0.95,), (1.2,)), tmp_path, scheduler="serial")
    assert "A_n_sem" not in ds and 0 < float(ds["A_n_error"][0, 0]) < 1e-6


def test_a_member_is_computed_by_one_process_at_a_time(tmp_path: Path) -> None:
    """A live lock refuses a second taker; a lock whose process is gone, or whose
    heartbeat stopped, is taken over."""
    lock = tmp_path / "m.lock"
    with (
        member_lock(lock),
        pytest.raises(MemberBusy, match="is being computed by"),
        member_lock(lock),
    ):
        pass
    assert not lock.exists()
    dead = multiprocessing.Process(target=time.sleep, args=(0,))
    dead.start()
    dead.join()
    lock.write_text(f"{os.uname().nodename} {dead.pid}\n")
    with member_lock(lock):
        assert lock.read_text().split()[1] == str(os.getpid())
    lock.write_text("another-host 1\n")
    old = time.time() - 2 * STALE_LOCK_S
    os.utime(lock, (old, old))
    with member_lock(lock):
        pass


def _write_many(path: str, tag: bytes, count: int) -> None:
    for _ in range(count):
        atomic_write_bytes(path, tag * 1000)


def test_concurrent_atomic_writes_never_lose_a_file(tmp_path: Path) -> None:
    """Two processes writing one target many times: no write fails, the target is always
    one whole write, and no temporary file is left."""
    target = str(tmp_path / "f.bin")
    procs = [
        multiprocessing.Process(target=_write_many, args=(target, tag, 300)) for tag in (b"a", b"b")
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    assert [p.exitcode for p in procs] == [0, 0]
    data = Path(target).read_bytes()
    assert data in (b"a" * 1000, b"b" * 1000)
    assert list(tmp_path.glob(".f.bin.*.tmp")) == []


def test_a_batch_cluster_is_built_from_options_without_a_queue() -> None:
    """``--scheduler slurm``/``pbs`` build dask-jobqueue clusters from the options; the
    job script carries them (one one-thread worker process per core), and nothing is
    submitted until the sweep scales it."""
    from ns_granular.app.cli.sweep import cluster_options
    from ns_granular.app.cluster import jobqueue_cluster

    options = cluster_options(
        ["queue=normal", "account=granular", "cores=8", "memory=16GB", "walltime=02:00:00"]
    )
    assert options["cores"] == 8
    slurm = jobqueue_cluster("slurm", options)
    try:
        script = slurm.job_script()
        for line in ("#SBATCH -p normal", "#SBATCH -A granular", "#SBATCH -t 02:00:00"):
            assert line in script, script
        assert "--nworkers 8" in script and "--nthreads 1" in script
        assert len(slurm.workers) == 0  # nothing submitted
    finally:
        slurm.close()
    pbs = jobqueue_cluster("pbs", {"queue": "workq"})
    try:
        assert "#PBS -q workq" in pbs.job_script()
    finally:
        pbs.close()
    with pytest.raises(ParameterError, match="cluster_options"):
        jobqueue_cluster("slurm", {"no_such_option": 1})
    with pytest.raises(ValueError, match="not KEY=VALUE"):
        cluster_options(["queue"])
