"""Kill tests: `dsmc shear` and a sweep, stopped by SIGINT or SIGKILL at an arbitrary
point (checkpoint writes included) and restarted, end with the uninterrupted result,
statistics included, and leave no temporary files."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ns_granular.core.io import read_dataset

CLI = [sys.executable, "-m", "ns_granular.app.cli"]
#: A cheap shear box (alpha 0.7: L_c about 15 lambda), theory start, a short window.
SHEAR = [
    "dsmc",
    "shear",
    "--alpha",
    "0.7",
    "--L-over-Lc",
    "1.3",
    "--cell-size",
    "0.5",
    "--initial",
    "theory",
    "--window",
    "150",
    "--settle",
    "10",
    "--json",
]
KEYS = (
    "A_n",
    "A_T",
    "omega_tilde",
    "cooling_ratio",
    "A_Pxx",
    "A_n_stderr",
    "A_T_stderr",
    "cooling_ratio_stderr",
    "collisions",
    "tau_final",
    "steps",
    "tau_shear",
)
#: Longest wait for a file to appear (seconds).
WAIT_S = 120


def _wait_for(path_or_glob, proc: subprocess.Popen, root: Path | None = None) -> None:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and proc.poll() is None:
        if (root is None and Path(path_or_glob).exists()) or (
            root is not None and list(root.glob(path_or_glob))
        ):
            return
        time.sleep(0.05)


def _as_from_a_terminal(cmd: list[str]) -> subprocess.Popen:
    """``cmd`` in a process group of its own, its stderr piped, SIGINT as from a terminal:
    the test runner's worker may ignore SIGINT, and an ignored signal stays ignored
    across exec."""
    return subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _run(args: list[str]) -> dict:
    out = subprocess.run([*CLI, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def straight_shear() -> dict:
    return _run(SHEAR)


@pytest.mark.parametrize(
    ("sig", "delay"),
    [
        (signal.SIGKILL, 0.3),
        pytest.param(signal.SIGKILL, 1.1, marks=pytest.mark.slow),
        (signal.SIGINT, 0.6),
    ],
)
def test_dsmc_shear_interrupted_and_resumed_equals_straight(
    tmp_path, straight_shear, sig, delay
) -> None:
    ck = tmp_path / "ck.npz"
    cmd = [*CLI, *SHEAR, "--checkpoint", str(ck), "--checkpoint-every", "5"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for(ck, proc)
    time.sleep(delay)
    if proc.poll() is None:
        os.kill(proc.pid, sig)
    _, err = proc.communicate()
    if sig == signal.SIGINT and proc.returncode != 0:
        assert proc.returncode == 130
        assert "--resume" in err and "Traceback" not in err
    resumed = _run([*SHEAR, "--checkpoint", str(ck), "--resume"])
    for key in KEYS:
        assert resumed[key] == straight_shear[key], key
    assert not list(tmp_path.glob(".*.tmp"))


SWEEP = [
    "sweep",
    "--model",
    "dsmc",
    "--alpha",
    "0.7",
    "--L-over-Lc",
    "1.3",
    "1.4",
    "--seeds",
    "1",
    "--cell-size",
    "0.5",
    "--window",
    "100",
    "--settle",
    "10",
    "--json",
]


def _merged(path: Path):
    ds = read_dataset(path)
    return {k: ds[k].values for k in ds.data_vars}


@pytest.fixture(scope="module")
def straight_sweep(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("straight")
    _run([*SWEEP, "--dir", str(d / "s"), "--scheduler", "serial", "--out", str(d / "sweep.nc")])
    return _merged(d / "sweep.nc")


@pytest.mark.parametrize(
    "when",
    [pytest.param("after a member", marks=pytest.mark.slow), "during the second member", "sigint"],
)
def test_sweep_killed_and_restarted_gives_the_same_dataset(tmp_path, straight_sweep, when) -> None:
    d = tmp_path / "sweep"
    cmd = [*CLI, *SWEEP, "--dir", str(d), "--scheduler", "serial", "--out", str(tmp_path / "m.nc")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if when == "after a member":
        _wait_for("members/*.nc", proc, d)
    else:
        _wait_for("checkpoints/*.npz", proc, d)
        time.sleep(0.4)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGINT if when == "sigint" else signal.SIGKILL)
    proc.wait()
    if when == "sigint" and proc.returncode != 0:
        assert proc.returncode == 130  # Ctrl-C: the checkpoint is written, exit 130
    _run([*SWEEP, "--dir", str(d), "--scheduler", "serial", "--out", str(tmp_path / "m.nc")])
    merged = _merged(tmp_path / "m.nc")
    assert merged.keys() == straight_sweep.keys()
    for k, v in straight_sweep.items():
        np.testing.assert_array_equal(merged[k], v, err_msg=k)
    assert not list(d.rglob(".*.tmp"))
    assert not list((d / "checkpoints").glob("*.npz"))  # finished members drop theirs


def test_local_cluster_equals_serial_and_is_quiet(tmp_path, straight_sweep) -> None:
    """Members run in dask worker processes give the serial numbers bit for bit (the
    DSMC's random streams depend on the seed only), and with ``-q`` neither the
    scheduler nor the workers write a line."""
    out = tmp_path / "m.nc"
    cmd = [*CLI, "-q", *SWEEP, "--dir", str(tmp_path / "s"), "--scheduler", "local"]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    merged = _merged(out)
    for k, v in straight_sweep.items():
        np.testing.assert_array_equal(merged[k], v, err_msg=k)


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_local_sweep_ctrl_c_ends_with_one_line(tmp_path, how: str) -> None:
    """A terminal's Ctrl-C reaches the whole process group, workers included; a process
    manager's SIGTERM reaches the client alone.  Either way the sweep exits 130 with its
    one line, naming the signal, with no traceback and no worker or tracker report."""
    d = tmp_path / "sweep"
    # members long enough (window 400) that the signal lands while they run
    longer = [*SWEEP[: SWEEP.index("--window") + 1], "400", *SWEEP[SWEEP.index("--window") + 2 :]]
    cmd = [*CLI, *longer, "--dir", str(d), "--scheduler", "local"]
    inherited = signal.getsignal(signal.SIGINT)
    proc = _as_from_a_terminal(cmd)
    _wait_for("checkpoints/*.npz", proc, d)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 130, (proc.returncode, err, inherited, sorted(d.rglob("*")))
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "interrupted" in lines[0] and "resume" in lines[0]
    assert ("SIGTERM" in lines[0]) == (how == "sigterm"), lines[0]


def test_a_lost_worker_is_one_line_and_its_member_is_retried(tmp_path, straight_sweep) -> None:
    """A worker process killed while it computes a member: the client says so in one
    line naming the member, the member is rerun on a worker (resumed from its
    checkpoint), and the merged sweep is the serial one bit for bit."""
    import psutil

    d, out = tmp_path / "sweep", tmp_path / "m.nc"
    cmd = [*CLI, *SWEEP, "--dir", str(d), "--scheduler", "local", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for("checkpoints/*.npz", proc, d)
    assert proc.poll() is None, "the sweep ended before a worker could be lost"
    # the local cluster's nannies live in the client; each spawns its worker process
    workers = [
        p
        for p in psutil.Process(proc.pid).children(recursive=True)
        if "spawn_main" in " ".join(p.cmdline())
    ]
    assert workers, "no worker process found"
    workers[0].kill()
    _, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 0, err
    lost = [line for line in err.splitlines() if "lost" in line]
    assert len(lost) == 1 and "worker" in lost[0], err
    assert "Traceback" not in err, err
    merged = _merged(out)
    for k, v in straight_sweep.items():
        np.testing.assert_array_equal(merged[k], v, err_msg=k)


@pytest.mark.slow
def test_a_lost_scheduler_is_one_line_that_says_what_is_kept(tmp_path) -> None:
    """A sweep on a scheduler that is killed mid-member ends with exit 2 and one line:
    the scheduler was lost, what is kept, how to resume; no dask traceback."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m"]
    scheduler = subprocess.Popen(
        [*dask, "distributed.cli.dask_scheduler", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [*dask, "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        d = tmp_path / "sweep"
        longer = [*SWEEP[: SWEEP.index("--window") + 1], "3000", "--tau-max", "9000"]
        longer += SWEEP[SWEEP.index("--window") + 2 :]
        cmd = [*CLI, *longer, "--dir", str(d), "--scheduler", address]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        _wait_for("checkpoints/*.npz", proc, d)
        scheduler.kill()
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        scheduler.kill()
        worker.kill()
    assert proc.returncode == 2, err
    assert err.splitlines() == [err.strip()], err
    assert "scheduler" in err and "was lost" in err and "resume" in err, err


def test_ctrl_c_of_a_local_sweep_stops_its_members(tmp_path, straight_sweep) -> None:
    """Ctrl-C of the client mid-member: it exits 130, no process of the sweep is left
    and nothing is written after it exits; the rerun gives the serial dataset bit for
    bit."""
    import psutil

    d, out = tmp_path / "sweep", tmp_path / "m.nc"
    proc = _as_from_a_terminal([*CLI, *SWEEP, "--dir", str(d), "--scheduler", "local"])
    _wait_for("checkpoints/*.npz", proc, d)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    children = psutil.Process(proc.pid).children(recursive=True)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 130, err
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, alive

    def files() -> dict[str, tuple[int, int]]:
        return {str(p): (p.stat().st_mtime_ns, p.stat().st_size) for p in d.rglob("*")}

    before = files()
    time.sleep(3)
    assert files() == before
    _run([*SWEEP, "--dir", str(d), "--scheduler", "serial", "--out", str(out)])
    merged = _merged(out)
    for k, v in straight_sweep.items():
        np.testing.assert_array_equal(merged[k], v, err_msg=k)


def test_dsmc_shear_interrupted_without_checkpoint_says_how_to_resume(capsys, monkeypatch) -> None:
    """Ctrl-C with no checkpoint file: the message says that none was written and how
    to ask for one, never to resume from nothing."""
    from dsmc.core import DSMCSimulation
    from ns_granular.app.cli import main

    step = DSMCSimulation.step
    calls = {"n": 0}

    def step_then_interrupt(self):  # the signal arrives inside the run, at its 20th step
        step(self)
        calls["n"] += 1
        if calls["n"] == 20:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(DSMCSimulation, "step", step_then_interrupt)
    code = main(SHEAR)
    err = capsys.readouterr().err
    assert code == 130, err
    assert "no checkpoint was written" in err
    assert "run with --checkpoint FILE" in err
    assert "--resume" not in err


def test_interrupt_between_run_steps_names_the_last_checkpoint(tmp_path) -> None:
    """A Ctrl-C outside the run's steps (where the stop rule is evaluated, or before the
    first step) names the last checkpoint where one exists, and nothing otherwise."""
    import argparse

    from ns_granular.app.cli.common import interrupt_message

    ck = tmp_path / "ck.npz"
    shear = argparse.Namespace(command="dsmc", scene="shear", checkpoint=str(ck))
    assert "nothing was written" in interrupt_message(shear, KeyboardInterrupt())
    ck.write_bytes(b"")
    message = interrupt_message(shear, KeyboardInterrupt())
    assert str(ck) in message and message.endswith("--resume")
    # dsmc hcs resumes as dsmc shear does: the same command (with its --checkpoint) and --resume
    hcs = argparse.Namespace(command="dsmc", scene="hcs", checkpoint=str(ck))
    assert interrupt_message(hcs, KeyboardInterrupt()).endswith("same command and --resume")


def test_sweep_with_unconverged_members_exits_3_and_says_why(tmp_path, capsys) -> None:
    """Members that stop at tau_max before their window is full: exit 3, and per
    point how many converged and why the others stopped."""
    from ns_granular.app.cli import main

    args = [a if a != "100" else "40" for a in SWEEP[:-1]]  # no --json: the text table
    code = main([*args, "--tau-max", "20", "--dir", str(tmp_path / "s"), "--scheduler", "serial"])
    captured = capsys.readouterr()
    assert code == 3, captured.err
    for ratio in ("1.3", "1.4"):
        assert f"alpha 0.7, L/L_c {ratio}: 0 of 1 members converged" in captured.err
    assert "stopped at tau_max 20" in captured.err
    assert "(0 of 1)" in captured.out


@pytest.mark.parametrize("quiet", [False, True])
def test_dsmc_shear_shows_progress_on_a_terminal(quiet: bool) -> None:
    """A long run is never silent on a terminal: the bar comes by default on a
    terminal's stderr, labelled with the seed and ending at the expected end (the
    shear label plus settle and window, not tau_max); ``-q`` silences it."""
    import fcntl
    import pty
    import struct
    import termios

    main_fd, tty_fd = pty.openpty()
    # a terminal of 120 columns (a new pseudo-terminal has none, and tqdm fits the bar to it)
    fcntl.ioctl(tty_fd, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    cmd = [*CLI, *(["-q"] if quiet else []), *SHEAR, "--seeds", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=tty_fd)
    os.close(tty_fd)
    seen = b""
    while True:
        try:
            chunk = os.read(main_fd, 4096)
        except OSError:  # the terminal closes when the run ends
            break
        if not chunk:
            break
        seen += chunk
    out, _ = proc.communicate()
    os.close(main_fd)
    assert proc.returncode == 0, seen.decode(errors="replace")[-2000:]
    json.loads(out)
    text = seen.decode(errors="replace")
    if quiet:
        assert text == ""
    else:
        assert "seed 2 of 2" in text
        totals = [float(t) for t in re.findall(r"/(\d+) collisions per particle", text)]
        assert totals, text
        assert max(totals) < 5000.0  # the expected end, far below tau_max
