"""Running a function over items on a dask cluster, or serially, so that stopping stops.

:class:`Executor` runs on a ``LocalCluster`` of one-thread worker processes, on the
scheduler at an address, or in this process.  Its client subscribes to the scheduler's
events and reports a lost worker (whose items dask retries on the others) in one line;
stopped, it sets a dask ``Event`` that running items poll (:func:`stop_poll`) so that
they write their checkpoints and end, and it cancels the waiting ones.
:func:`member_lock` keeps a second process from computing the same item.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ns_granular.core.names import JOBQUEUE_NAMES
from ns_granular.core.validate import ParameterError

__all__ = [
    "Executor",
    "MemberBusy",
    "SchedulerLost",
    "SweepError",
    "check_scheduler",
    "is_comm_error",
    "jobqueue_cluster",
    "member_lock",
    "stop_poll",
]

logger = logging.getLogger(__name__)

#: The dask-jobqueue cluster class of each batch system.
JOBQUEUE_CLASSES = dict(zip(JOBQUEUE_NAMES, ("PBSCluster", "SLURMCluster"), strict=True))
#: What every batch job runs unless told otherwise: one-thread worker processes (the
#: members are single-threaded), one per core.
JOBQUEUE_DEFAULTS = {"cores": 1, "processes": 1, "memory": "2GB", "walltime": "24:00:00"}
#: Seconds to wait for a dask scheduler at an address before giving up.
CONNECT_TIMEOUT_S = 5.0
#: Times dask reruns an item whose computation raised (a lost worker's items are
#: rescheduled by the scheduler itself).
RETRIES = 1
#: Seconds between a running item's polls of its client's stop event.
STOP_POLL_S = 2.0
#: Seconds the client waits, once stopped, for running items to write checkpoints.
STOP_GRACE_S = 30.0
#: Seconds between a holder's touches of its lock.
LOCK_HEARTBEAT_S = 20.0
#: Age in seconds of a lock whose holder is taken to be gone.
STALE_LOCK_S = 300.0


def stop_poll(name: str | None) -> Callable[[], bool] | None:
    """A function that says, at most every :data:`STOP_POLL_S`, whether the client
    set its stop event (None outside a dask worker)."""
    if name is None:
        return None
    from distributed import Event

    event = Event(name)
    last = [time.monotonic()]

    def stop() -> bool:
        now = time.monotonic()
        if now - last[0] < STOP_POLL_S:
            return False
        last[0] = now
        try:
            return bool(event.is_set())
        except Exception:  # the scheduler is gone: the client cannot collect it
            return True

    return stop


class MemberBusy(RuntimeError):
    """Another live process computes this member."""


@contextlib.contextmanager
def member_lock(path: Path) -> Iterator[None]:
    """Hold ``path`` as a lock (host and pid inside, touched every
    :data:`LOCK_HEARTBEAT_S`), taking over a stale one (module docstring)."""
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            holder = _stale_holder(path)
            if holder is None:
                msg = f"{path.stem} is being computed by {path.read_text().strip()!r}"
                raise MemberBusy(msg) from None
            stale = path.with_name(f"{path.name}.stale.{os.getpid()}")
            with contextlib.suppress(FileNotFoundError):  # one taker wins the rename
                os.replace(path, stale)
                stale.unlink()
                logger.info("took over the stale lock of %s (%s)", path.stem, holder)
    else:
        msg = f"could not take the lock {path}"
        raise MemberBusy(msg)
    with os.fdopen(fd, "w") as fh:
        fh.write(me + "\n")
    done = threading.Event()

    def heartbeat() -> None:
        while not done.wait(LOCK_HEARTBEAT_S):
            with contextlib.suppress(OSError):
                os.utime(path)

    beat = threading.Thread(target=heartbeat, daemon=True)
    beat.start()
    try:
        yield
    finally:
        done.set()
        beat.join()
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _stale_holder(path: Path) -> str | None:
    """The holder of a stale lock (None: the lock is live)."""
    try:
        holder = path.read_text().strip()
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return "gone"
    host, _, pid = holder.partition(" ")
    if host == socket.gethostname() and pid.isdigit():
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return holder
        except PermissionError:
            pass
    return holder if age > STALE_LOCK_S else None


def jobqueue_cluster(kind: str, options: dict[str, Any] | None = None) -> Any:
    """The dask-jobqueue cluster of batch system ``kind`` (``slurm``: ``SLURMCluster``,
    ``pbs``: ``PBSCluster``), not yet scaled: nothing is submitted until it is.

    ``options`` are the cluster class's own (``queue``, ``account``, ``cores``,
    ``memory``, ``walltime``, ``job_extra_directives``, ...) over
    :data:`JOBQUEUE_DEFAULTS`; with ``cores`` and no ``processes``, one one-thread worker
    process per core.  Raises ParameterError when dask-jobqueue is not installed (the
    ``hpc`` extra) or an option is not the class's.
    """
    try:
        import dask_jobqueue
    except ImportError:
        msg = f"{{scheduler}} {kind!r} needs dask-jobqueue: pip install 'ns-granular[hpc]'"
        raise ParameterError(msg, "scheduler") from None
    given = dict(options or {})
    if "cores" in given and "processes" not in given:
        given["processes"] = given["cores"]
    cls = getattr(dask_jobqueue, JOBQUEUE_CLASSES[kind])
    try:
        return cls(**{**JOBQUEUE_DEFAULTS, **given})
    except (TypeError, ValueError) as err:  # an option the class does not take
        reason = str(err).splitlines()[0].replace("{", "{{").replace("}", "}}")
        msg = f"{{cluster_options}} {sorted(given)}: {reason}"
        raise ParameterError(msg, "cluster_options") from None


def check_scheduler(scheduler: str) -> str:
    """``local``, ``serial``, a batch system (``slurm``, ``pbs``: :func:`jobqueue_cluster`)
    or a scheduler address (``tcp://host:port`` or ``host:port``)."""
    if scheduler in ("local", "serial", *JOBQUEUE_NAMES):
        return scheduler
    if ":" in scheduler:
        port = scheduler.rsplit(":", 1)[1]
        if port.isdigit() and 0 < int(port) < 65536:
            return scheduler
        raise ParameterError(
            f"{{scheduler}} {scheduler!r}: the port {port!r} is not a number from 1 to "
            f"65535; give an address such as tcp://127.0.0.1:8786",
            "scheduler",
        )
    raise ParameterError(
        f"{{scheduler}} {scheduler!r} is neither 'local', 'serial', a batch system "
        f"({', '.join(JOBQUEUE_NAMES)}) nor a scheduler address such as tcp://127.0.0.1:8786",
        "scheduler",
    )


def _quiet_shutdown() -> None:
    """Report only errors from dask's loggers, in the process that runs it, and drop the
    report of a dask client that finds its event loop already closed when it is
    collected (a cancelled worker's, at its exit)."""
    logging.getLogger("distributed").setLevel(logging.ERROR)
    previous = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        owner = getattr(unraisable.object, "__qualname__", "")
        if isinstance(unraisable.exc_value, RuntimeError) and owner == "Client.__del__":
            return
        previous(unraisable)

    sys.unraisablehook = hook


@contextlib.contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """Start processes that ignore SIGINT: a terminal's Ctrl-C reaches the whole process
    group, and the workers are stopped by the client (which keeps the finished members)
    rather than each printing its own traceback."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    # killed workers leave semaphores that multiprocessing's tracker cleans up, with a
    # warning of its own process about it
    warnings_env = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = ",".join(
        filter(None, [warnings_env, "ignore:resource_tracker:UserWarning"])
    )
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if warnings_env is None:
            del os.environ["PYTHONWARNINGS"]
        else:
            os.environ["PYTHONWARNINGS"] = warnings_env


class SweepError(RuntimeError):
    """A sweep that could not finish: its finished members are kept (the message says
    where and how to resume)."""


class SchedulerLost(RuntimeError):
    """The client lost its dask scheduler, and with it the items still running."""


class Executor:
    """Runs a function over items serially or on a dask cluster and yields (item,
    result or the exception it raised) as they finish; reports lost workers; stops the
    running items when stopped (they poll :func:`stop_poll` of ``stop_name``)."""

    def __init__(
        self, scheduler: str, workers: int, cluster_options: dict[str, Any] | None = None
    ) -> None:
        self.scheduler = scheduler
        self.client: Any = None
        self.cluster: Any = None
        self.futures: list[Any] = []
        self.stop_name = f"ns-granular-sweep-stop-{os.getpid()}-{time.time_ns()}"
        self.dask_levels: dict[str, int] = {}
        if scheduler == "serial":
            return
        from distributed import Client, LocalCluster

        if not logger.isEnabledFor(logging.INFO):
            # dask's own reports of a lost worker or scheduler are tracebacks; the
            # executor says each in one line (dask's shown with -v); restored at close
            self.dask_levels = {name: log.level for name, log in _dask_loggers()}
            for _, log in _dask_loggers():
                log.setLevel(logging.CRITICAL)

        if scheduler == "local":
            with _workers_ignore_sigint():
                self.cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0"
                )
            self.client = Client(self.cluster)
        elif scheduler in JOBQUEUE_NAMES:
            self.cluster = jobqueue_cluster(scheduler, cluster_options)
            self.cluster.scale(jobs=workers)  # ``workers`` batch jobs
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as err:
                msg = (
                    f"scheduler {scheduler}: no dask scheduler answered within "
                    f"{CONNECT_TIMEOUT_S:g} s ({type(err).__name__}); start one (dask "
                    f"scheduler) or run on a local cluster or serially"
                )
                raise ValueError(msg) from None
        self.client.subscribe_topic("all", self._event)

    def _event(self, event: tuple[float, dict[str, Any]]) -> None:
        msg = event[1]
        if isinstance(msg, dict) and msg.get("action") == "remove-worker":
            if msg.get("expected"):
                return
            running = sorted(str(k) for k in msg.get("processing-tasks", ()))
            logger.warning(
                "worker %s lost; %s",
                msg.get("worker", "?"),
                f"members retried on the others: {', '.join(running)}"
                if running
                else "it ran no member",
            )

    def map(
        self, fn: Callable[..., Any], items: list[Any], *args: Any, key: Callable[[Any], str]
    ) -> Iterator[tuple[Any, Any]]:
        """``fn(item, *args, stop_event)`` for each item: (item, its result or the
        exception it raised), as they finish; a result of None (an item stopped by this
        client) is not yielded.  ``stop_event`` is None when run serially (the process's
        own signals stop it)."""
        if self.client is None:
            for item in items:
                try:
                    yield item, fn(item, *args, None)
                except Exception as err:  # reported, as dask reports a task's
                    yield item, err
            return
        from distributed import as_completed

        by_key = {key(item): item for item in items}
        ended = 0
        self.futures = [
            self.client.submit(
                fn, item, *args, self.stop_name, key=key(item), pure=False, retries=RETRIES
            )
            for item in items
        ]
        for future in as_completed(self.futures):
            item = by_key[str(future.key)]
            if future.status == "error":
                ended += 1
                yield item, future.exception()
            elif future.status == "finished":
                ended += 1
                result = future.result()
                if result is not None:  # None: stopped by this client
                    yield item, result
        if ended < len(items):  # the futures were lost with the scheduler
            msg = f"{len(items) - ended} of {len(items)} items ended with the scheduler"
            raise SchedulerLost(msg)

    def stop(self) -> int:
        """Stop the running members (they write their checkpoints), cancel the rest;
        return how many were still running or waiting."""
        if self.client is None:
            return 0
        pending = [f for f in self.futures if not f.done()]
        with contextlib.suppress(Exception):
            from distributed import Event, wait

            Event(self.stop_name, client=self.client).set()
            wait(pending, timeout=STOP_GRACE_S)
        with contextlib.suppress(Exception):
            self.client.cancel(pending, force=True)
        return len(pending)

    def scheduler_lost(self) -> bool:
        """Whether the client lost its scheduler."""
        return self.client is not None and self.client.status not in ("running", "connecting")

    def close(self, quiet: bool) -> None:
        """Close the client (and the local cluster); ``quiet``: after a stop, without the
        workers' reports of it."""
        if self.client is None:
            return
        with contextlib.suppress(Exception):
            self.client.unsubscribe_topic("all")
        if quiet and not logger.isEnabledFor(logging.INFO):
            # the stopped members' reports are the expected end, not news (shown with -v)
            with contextlib.suppress(Exception):
                self.client.run(_quiet_shutdown)
            _quiet_shutdown()
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()
        for name, log in _dask_loggers():
            if name in self.dask_levels:
                log.setLevel(self.dask_levels[name])


def _dask_loggers() -> list[tuple[str, logging.Logger]]:
    """dask.distributed's loggers (each may carry a level of its own from dask's config)."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    return [(n, logging.getLogger(n)) for n in ["distributed", *names]]


def is_comm_error(exc: BaseException) -> bool:
    """Whether ``exc`` is the loss of the connection to the scheduler."""
    if isinstance(exc, SchedulerLost):
        return True
    try:
        from distributed.comm.core import CommClosedError
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, CommClosedError | OSError | TimeoutError)
