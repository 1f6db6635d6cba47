r"""Sweeps over (alpha, L/L_c, seed) for every model through one interface.

A sweep is a set of *members*, one (model, alpha, L/L_c, seed) each.  A member's result
is a small netCDF file of scalars (and, for the DSMC, the mean aligned profiles) in
``<directory>/members``, written atomically when the member finishes; a DSMC member
checkpoints while it runs, in ``<directory>/checkpoints``.  Running the same sweep
again skips the finished members and resumes the started ones, bit for bit, so a sweep
killed at any point and restarted gives the same Dataset.  :func:`merge` collects the
members into one Dataset over (alpha, L_over_Lc, seed) with ``<name>_mean`` and
``<name>_sem`` over the seeds (:func:`dsmc.statistics.ensemble_estimate`).

Members run on a ``dask.distributed`` cluster (a ``LocalCluster`` of one-thread worker
processes by default, or the scheduler at an address) or serially in this process.

Models: ``dsmc`` (:mod:`dsmc.shear`), ``kinetic`` (the Shakhov model, default grid),
``newton`` (1D Navier-Stokes, Newton, spectral), ``paper`` (eqs. 3.20-3.26) and ``wnl``
(the consistent weakly nonlinear theory).  Only
the DSMC has seeds; the others run once per point (seed 0).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.names import COLLISION_NAMES, SWEEP_MODEL_NAMES
from ns_granular.core.validate import (
    ParameterError,
    check_alpha,
    check_dim,
    check_integer,
    check_positive,
)

__all__ = ["MODELS", "Member", "SweepConfig", "merge", "run_member", "run_sweep"]

logger = logging.getLogger(__name__)

#: Models a sweep can run.
MODELS = SWEEP_MODEL_NAMES
#: Seconds to wait for a dask scheduler at an address before giving up.
CONNECT_TIMEOUT_S = 5.0
#: Observables collected from every model (the DSMC adds its pressure-tensor keys).
VALUE_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")


@dataclass(frozen=True)
class SweepConfig:
    """A sweep.

    Attributes
    ----------
    model
        One of :data:`MODELS`.
    alphas, ratios
        Coefficients of restitution and box sizes L/L_c.
    dim
        Dimension.
    seeds, first_seed
        DSMC seeds per point: first_seed, first_seed + 1, ...
    cell_size, dt, per_cell, collisions, initial, tau_max, window, settle
        DSMC options (:class:`dsmc.shear.ShearConfig`, :class:`dsmc.core.DSMCConfig`).

    Examples
    --------
    >>> from ns_granular import SweepConfig
    >>> cfg = SweepConfig("newton", (0.9, 0.95), (1.1, 1.2))
    >>> len(cfg.members())
    4
    """

    model: str
    alphas: tuple[float, ...]
    ratios: tuple[float, ...]
    _: dataclasses.KW_ONLY
    dim: int = 2
    seeds: int = 1
    first_seed: int = 0
    cell_size: float = 0.25
    dt: float = 0.1
    per_cell: float = 10.0
    collisions: str = "cell"
    initial: str = "theory"
    tau_max: float = 6000.0
    window: float | None = None
    settle: float | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError(f"{{model}} {self.model!r} is not one of {MODELS}", "model")
        if not self.alphas or not self.ratios:
            raise ParameterError(
                "a sweep needs at least one of {alphas} and one of {ratios}", "alphas", "ratios"
            )
        for a in self.alphas:
            check_alpha(a, inelastic=True)
        for r in self.ratios:
            if not (math.isfinite(r) and r > 1):
                raise ParameterError(
                    f"{{ratios}} {r} must exceed 1: the free shear state needs L > L_c", "ratios"
                )
        check_dim(self.dim)
        check_integer(self.seeds, "seeds", minimum=1)
        check_integer(self.first_seed, "first_seed", minimum=0)
        check_positive(self.per_cell, "per_cell")
        if self.collisions not in COLLISION_NAMES:
            msg = f"{{collisions}} {self.collisions!r} is not one of {COLLISION_NAMES}"
            raise ParameterError(msg, "collisions")

    def members(self) -> list[Member]:
        seeds = (
            range(self.first_seed, self.first_seed + self.seeds) if self.model == "dsmc" else [0]
        )
        return [
            Member(self.model, float(a), float(r), int(s))
            for a in self.alphas
            for r in self.ratios
            for s in seeds
        ]


@dataclass(frozen=True)
class Member:
    """One point of a sweep."""

    model: str
    alpha: float
    L_over_Lc: float
    seed: int

    @property
    def name(self) -> str:
        return f"{self.model}_a{self.alpha:.4f}_R{self.L_over_Lc:.4f}_s{self.seed}"


def _dsmc_shear_config(member: Member, config: SweepConfig) -> Any:
    """The DSMC run of one member (raises ParameterError on a bad setting)."""
    from dsmc.core import DSMCConfig
    from dsmc.shear import ShearConfig
    from ns_granular.core.scene import Scene

    scene = Scene(member.alpha, config.dim, L_over_Lc=member.L_over_Lc)
    dsmc = DSMCConfig.from_per_cell(
        scene,
        config.per_cell,
        cell_size=config.cell_size,
        dt=config.dt,
        seed=member.seed,
        collisions=config.collisions,
    )
    return ShearConfig(
        dsmc,
        tau_max=config.tau_max,
        window=config.window,
        settle=config.settle,
        initial=config.initial,
    )


def _dsmc_member(member: Member, config: SweepConfig, checkpoint: Path) -> xr.Dataset:
    from dsmc.shear import run_shear

    shear = _dsmc_shear_config(member, config)
    res = run_shear(
        shear, checkpoint=checkpoint, resume=checkpoint if checkpoint.exists() else None
    )
    out = res.dataset.drop_dims("tau")
    out.attrs["success"] = int(res.success)
    out.attrs["message"] = res.message
    return out


def _model_member(member: Member, config: SweepConfig) -> xr.Dataset:
    from ns_granular.core.scene import Scene
    from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

    attrs: dict[str, Any] = {}
    scene = Scene(member.alpha, config.dim, L_over_Lc=member.L_over_Lc)
    if member.model == "newton":
        from ns_granular.navier_stokes.newton import SteadyConfig, solve_steady

        res = solve_steady(SteadyConfig(scene))
        attrs.update({k: float(res.values[k]) for k in VALUE_KEYS})
        attrs.update({f"{k}_stderr": res.error(k) for k in VALUE_KEYS})
        attrs["wall_s"] = res.wall_s
    elif member.model == "kinetic":
        from ns_granular.kinetic.steady import KineticConfig, solve_kinetic

        kin = solve_kinetic(
            KineticConfig(Scene(member.alpha, config.dim, L_over_Lc=member.L_over_Lc))
        )
        attrs.update({k: float(kin.values[k]) for k in VALUE_KEYS})
        attrs.update({f"{k}_stderr": kin.error(k) for k in VALUE_KEYS})
        attrs.update(wall_s=kin.wall_s, message=kin.message)
        attrs["success"] = int(kin.success)
        return xr.Dataset(attrs=attrs)
    else:
        fn = free_shear_state if member.model == "paper" else weakly_nonlinear_shear_state
        th = fn(member.alpha, config.dim, L_over_Lc=member.L_over_Lc)
        attrs.update(
            A_n=th.A,
            A_T=th.A,
            omega_tilde=th.omega_tilde,
            cooling_ratio=th.cooling_ratio,
            energy_ratio=th.energy_ratio,
        )
        attrs.update({f"{k}_stderr": 0.0 for k in VALUE_KEYS})
    attrs["success"] = 1
    return xr.Dataset(attrs=attrs)


def run_member(member: Member, config: SweepConfig, directory: str | Path) -> Path:
    """Run one member (resuming its checkpoint) and write its file atomically."""
    from ns_granular.core.version import version

    root = Path(directory)
    target = root / "members" / f"{member.name}.nc"
    if target.exists():
        return target
    if member.model == "dsmc":
        ckpt = root / "checkpoints" / f"{member.name}.npz"
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        ds = _dsmc_member(member, config, ckpt)
    else:
        ds = _model_member(member, config)
    ds.attrs.update(
        model=member.model,
        alpha=member.alpha,
        L_over_Lc=member.L_over_Lc,
        dim=config.dim,
        seed=member.seed,
        sweep_json=json.dumps(dataclasses.asdict(config), default=str),
        ns_granular_version=version(),
    )
    write_dataset(ds, target)
    if member.model == "dsmc":
        (root / "checkpoints" / f"{member.name}.npz").unlink(missing_ok=True)
    return target


def check_scheduler(scheduler: str) -> str:
    """``local``, ``serial`` or a scheduler address (``tcp://host:port`` or ``host:port``)."""
    if scheduler in ("local", "serial"):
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
        f"{{scheduler}} {scheduler!r} is neither 'local', 'serial' nor a scheduler address "
        f"such as tcp://127.0.0.1:8786",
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


def _executor(scheduler: str, workers: int) -> tuple[Callable[..., Iterable[Path]], Any]:
    """A function mapping run_member over members, and what to close afterwards."""
    if scheduler == "serial":

        def serial(members: list[Member], config: SweepConfig, directory: Path) -> Iterable[Path]:
            for m in members:
                yield run_member(m, config, directory)

        return serial, None
    from distributed import Client, LocalCluster, as_completed

    if scheduler == "local":
        with _workers_ignore_sigint():
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0"
            )
        client = Client(cluster)
    else:
        cluster = None
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            msg = (
                f"scheduler {scheduler}: no dask scheduler answered within "
                f"{CONNECT_TIMEOUT_S:g} s ({type(err).__name__}); start one (dask scheduler) "
                f"or run on a local cluster or serially"
            )
            raise ValueError(msg) from None

    def distributed(members: list[Member], config: SweepConfig, directory: Path) -> Iterable[Path]:
        futures = [
            client.submit(run_member, m, config, directory, key=m.name, pure=False) for m in members
        ]
        for f in as_completed(futures):
            yield f.result()

    def close(interrupted: bool) -> None:
        if interrupted and not logger.isEnabledFor(logging.INFO):
            # the running members are cancelled: the workers' and nanny's reports of it
            # are the expected end, not news (shown with -v)
            with contextlib.suppress(Exception):
                client.run(_quiet_shutdown)
            _quiet_shutdown()
        client.close()
        if cluster is not None:
            cluster.close()

    return distributed, close


def run_sweep(
    config: SweepConfig,
    directory: str | Path,
    *,
    scheduler: str = "local",
    workers: int = 2,
    progress: bool = False,
) -> xr.Dataset:
    """Run the sweep's unfinished members and return :func:`merge` of all of them.

    ``scheduler`` is ``"local"`` (a dask LocalCluster of ``workers`` processes),
    ``"serial"`` (this process) or the address of a dask scheduler.
    """
    from tqdm.auto import tqdm

    check_integer(workers, "workers", minimum=1)
    check_scheduler(scheduler)
    # the client's path: a worker resolves a relative one in its own working directory
    root = Path(directory).resolve()
    members = config.members()
    if config.model == "dsmc":  # a bad setting is refused here, before any member runs
        for member in members:
            _dsmc_shear_config(member, config)
    (root / "members").mkdir(parents=True, exist_ok=True)
    todo = [m for m in members if not (root / "members" / f"{m.name}.nc").exists()]
    logger.info("%d of %d members to run", len(todo), len(members))
    if todo:
        if len(todo) < len(members):
            logger.warning(
                "resuming: %d of %d members done in %s", len(members) - len(todo), len(members),
                root / "members",
            )  # fmt: skip
        mapper, close = _executor(scheduler, workers)
        interrupted = True
        try:
            for path in tqdm(mapper(todo, config, root), total=len(todo), disable=not progress):
                logger.info("finished %s", path.name)
            interrupted = False
        finally:
            if close is not None:
                close(interrupted)
    return merge(root, [m.name for m in members])


def merge(directory: str | Path, names: Iterable[str] | None = None) -> xr.Dataset:
    """Members of ``directory`` (all, or those named) as one Dataset over
    (alpha, L_over_Lc, seed), with ``<key>_mean`` and ``<key>_sem`` over the seeds.

    Unconverged members do not enter the means; the attribute ``unconverged`` lists
    them (JSON: alpha, L_over_Lc, seed and the member's message), and
    ``members_count`` counts every member of a point.
    """
    from dsmc.statistics import ensemble_estimate

    root = Path(directory) / "members"
    paths = sorted(root.glob("*.nc")) if names is None else [root / f"{n}.nc" for n in names]
    paths = [p for p in paths if p.exists()]
    if not paths:
        msg = f"no finished members in {root}"
        raise ValueError(msg)
    rows = [read_dataset(p).attrs for p in paths]
    models = {r["model"] for r in rows}
    if len(models) > 1:
        msg = f"members of several models in {root}: {sorted(models)}; merge one at a time"
        raise ValueError(msg)
    alphas = sorted({float(r["alpha"]) for r in rows})
    ratios = sorted({float(r["L_over_Lc"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    keys = [k for k in rows[0] if f"{k}_stderr" in rows[0]]
    shape = (len(alphas), len(ratios), len(seeds))
    members = np.zeros(shape[:2], dtype=np.int64)
    unconverged = []
    data = {k: np.full(shape, np.nan) for k in keys}
    data.update({f"{k}_stderr": np.full(shape, np.nan) for k in keys})
    for r in rows:
        idx = (
            alphas.index(float(r["alpha"])),
            ratios.index(float(r["L_over_Lc"])),
            seeds.index(int(r["seed"])),
        )
        members[idx[:2]] += 1
        if int(r.get("success", 1)):
            for k in keys:
                data[k][idx] = float(r[k])
                data[f"{k}_stderr"][idx] = float(r[f"{k}_stderr"])
        else:
            unconverged.append(
                {
                    "alpha": float(r["alpha"]),
                    "L_over_Lc": float(r["L_over_Lc"]),
                    "seed": int(r["seed"]),
                    "message": str(r.get("message", "")),
                }
            )
    dims = ("alpha", "L_over_Lc", "seed")
    ds = xr.Dataset(
        {k: (dims, v) for k, v in data.items()},
        coords={"alpha": alphas, "L_over_Lc": ratios, "seed": seeds},
    )
    for k in keys:
        mean = np.full(shape[:2], np.nan)
        sem = np.full(shape[:2], np.nan)
        for i in range(shape[0]):
            for j in range(shape[1]):
                ok = np.isfinite(data[k][i, j])
                if ok.any():
                    mean[i, j], sem[i, j] = ensemble_estimate(
                        data[k][i, j][ok], data[f"{k}_stderr"][i, j][ok]
                    )
        ds[f"{k}_mean"] = (dims[:2], mean)
        ds[f"{k}_sem"] = (dims[:2], sem)
        ds[f"{k}_count"] = (dims[:2], np.isfinite(data[k]).sum(axis=2))
    ds["members_count"] = (dims[:2], members)
    ds.attrs.update(
        model=models.pop(),
        members=len(rows),
        dim=int(rows[0]["dim"]),
        unconverged=json.dumps(unconverged),
    )
    return ds
