r"""Sweeps over (alpha, L/L_c, seed) for every registered model, resumable, on a cluster.

A sweep is a set of *members*, one (model, alpha, L/L_c, seed) each, run through the
model's :class:`~ns_granular.core.model.Model` interface.  A member *is* its full
configuration: the model, the scene (alpha, dimension, coefficient set, L/L_c), the
fidelity, every option, the seed and the member format.  Its file name carries a hash of
that configuration, and the file stores it (``member_json``):

``<directory>/members/<model>_a<alpha>_R<L/L_c>_s<seed>_<hash>.nc``

A folder that holds members of other settings is refused, naming the setting that
differs, unless the new members are asked to go beside the old ones (``beside``): a
member is never reused for another configuration.

Each member runs on a worker, which returns its result to the client; the client writes
it atomically.  A cluster needs no shared filesystem for the results.  A member that
checkpoints (the DSMC) writes its checkpoint in ``<directory>/checkpoints`` on the
worker's filesystem, beside a lock that keeps a second process from computing it at the
same time (a lock whose process is gone, or whose heartbeat stopped
:data:`~ns_granular.app.cluster.STALE_LOCK_S` ago, is taken over).  Running the same
sweep again skips the finished members and resumes the started ones, bit for bit.

Stopping the client (SIGINT, SIGTERM) stops its members: the client sets a stop event
that running DSMC members poll, writing their checkpoints, cancels the rest and ends
with one line that says what is kept.  A lost worker's members are retried on the
others (one line each), a lost scheduler ends the sweep with one line, and a member that
fails is reported and recorded.

Members run on a ``dask.distributed`` cluster (a ``LocalCluster`` of one-thread worker
processes by default, or the scheduler at an address) or serially in this process.
:func:`merge` collects the members into one Dataset over (alpha, L_over_Lc, seed): for a
model with seeds, ``<key>_mean`` and ``<key>_sem`` over them
(:func:`dsmc.statistics.ensemble_estimate`); for a deterministic model, its value as
``<key>_mean`` and its numerical error bound as ``<key>_error``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import signal
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ns_granular.app.cluster import (
    Executor,
    SweepError,
    check_scheduler,
    is_comm_error,
    member_lock,
    stop_poll,
)
from ns_granular.app.models import get_model
from ns_granular.core.interrupts import RunInterrupted
from ns_granular.core.io import read_dataset, write_dataset
from ns_granular.core.model import Model, Request, RunControl
from ns_granular.core.names import COEFFICIENT_NAMES, COLLISION_NAMES, FIDELITY_NAMES
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.validate import (
    ParameterError,
    check_alpha,
    check_dim,
    check_integer,
    check_positive,
)

__all__ = ["Member", "SweepConfig", "SweepError", "merge", "run_sweep"]

logger = logging.getLogger(__name__)

#: Observables collected from every model.
VALUE_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "energy_ratio")
#: Version of a member file's contents (its identity and error keys).
MEMBER_FORMAT = 2
#: Characters of the configuration hash in a member's name.
HASH_CHARS = 10
#: The fields of a sweep that say what it sweeps (the rest are its models' options).
SWEEP_FIELDS = frozenset(
    ("model", "alphas", "ratios", "dim", "coefficients", "fidelity", "seeds", "first_seed")
)
#: Options every member sets where its model takes them: one seed per member, and the
#: raw measurement (the calibrations are built from it).
MEMBER_FIXED_OPTIONS = {"seeds": 1, "correct": False}


@dataclass(frozen=True)
class SweepConfig:
    """A sweep.

    Attributes
    ----------
    model
        A registered model (:data:`ns_granular.app.models.MODELS`).
    alphas, ratios
        Coefficients of restitution and box sizes L/L_c.
    dim
        Dimension.
    coefficients
        Transport-coefficient set of the scene (it sets L_c).
    fidelity
        Fidelity preset of the model (its grid; the DSMC takes the options below).
    seeds, first_seed
        Seeds per point of a model with a random stream: first_seed, first_seed + 1, ...
    cell_size, dt, per_cell, collisions, initial, tau_max, window, settle
        Options of the models that take them (the DSMC: :class:`dsmc.shear.ShearConfig`,
        :class:`dsmc.core.DSMCConfig`).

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
    coefficients: str = "granular"
    fidelity: str = "default"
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
        get_model(self.model)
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
        if self.coefficients not in COEFFICIENT_NAMES:
            msg = f"{{coefficients}} {self.coefficients!r} is not one of {COEFFICIENT_NAMES}"
            raise ParameterError(msg, "coefficients")
        if self.fidelity not in FIDELITY_NAMES:
            msg = f"{{fidelity}} {self.fidelity!r} is not one of {FIDELITY_NAMES}"
            raise ParameterError(msg, "fidelity")
        check_integer(self.seeds, "seeds", minimum=1)
        check_integer(self.first_seed, "first_seed", minimum=0)
        check_positive(self.per_cell, "per_cell")
        if self.collisions not in COLLISION_NAMES:
            msg = f"{{collisions}} {self.collisions!r} is not one of {COLLISION_NAMES}"
            raise ParameterError(msg, "collisions")

    @property
    def model_object(self) -> Model:
        """The registered model."""
        return get_model(self.model)

    def members(self) -> list[Member]:
        """Every member, with its identity."""
        model = self.model_object
        seeds = range(self.first_seed, self.first_seed + self.seeds) if model.seeded else [0]
        return [
            Member(self.model, float(a), float(r), int(s), self._identity(model, a, r, s))
            for a in self.alphas
            for r in self.ratios
            for s in seeds
        ]

    def _identity(self, model: Model, alpha: float, ratio: float, seed: int) -> str:
        # the sweep's option fields that the model takes (the DSMC's discretisation and
        # protocol), and the fixed ones
        fields = {f.name for f in dataclasses.fields(self)} - SWEEP_FIELDS
        options = {k: getattr(self, k) for k in model.options if k in fields}
        options.update({k: v for k, v in MEMBER_FIXED_OPTIONS.items() if k in model.options})
        identity = {
            "format": MEMBER_FORMAT,
            "model": model.name,
            "alpha": float(alpha),
            "dim": self.dim,
            "coefficients": self.coefficients,
            "L_over_Lc": float(ratio),
            "fidelity": self.fidelity,
            "options": dict(sorted(options.items())),
            "seed": int(seed),
        }
        return json.dumps(identity, sort_keys=True)


@dataclass(frozen=True)
class Member:
    """One point of a sweep, and its full configuration as canonical JSON."""

    model: str
    alpha: float
    L_over_Lc: float
    seed: int
    identity: str

    @property
    def key(self) -> str:
        """The hash of the configuration in the member's name."""
        return hashlib.sha256(self.identity.encode()).hexdigest()[:HASH_CHARS]

    @property
    def name(self) -> str:
        return f"{self.point}_{self.key}"

    @property
    def point(self) -> str:
        """The name without its hash: model, alpha, L/L_c and seed."""
        return f"{self.model}_a{self.alpha:.4f}_R{self.L_over_Lc:.4f}_s{self.seed}"

    def scene(self) -> Scene:
        cfg = json.loads(self.identity)
        return Scene(
            self.alpha, cfg["dim"], L_over_Lc=self.L_over_Lc, coefficients=cfg["coefficients"]
        )

    def request(self) -> Request:
        cfg = json.loads(self.identity)
        # a member runs to its end: its model's default budget does not apply
        return Request(
            fidelity=cfg["fidelity"],
            budget_s=math.inf,
            options=tuple(cfg["options"].items()),
            seed=self.seed,
        )

    def configure(self) -> Any:
        """The model's configuration (ParameterError on a bad setting)."""
        return get_model(self.model).configure(self.scene(), self.request())


# ------------------------------------------------------------------ one member
def member_dataset(member: Member, res: RunResult) -> xr.Dataset:
    """A member's file: the result's sweep data (profiles), its values with their
    errors (``<key>_stderr`` for standard errors, ``<key>_error`` for bounds), its
    outcome and its identity."""
    from ns_granular.core.version import version

    ds = res.sweep_data()
    suffix = "_error" if res.errors_are_bounds else "_stderr"
    attrs: dict[str, Any] = {}
    for k in VALUE_KEYS:
        value = res.values.get(k, math.nan)
        attrs[k] = float(value)
        attrs[f"{k}{suffix}"] = res.numerical_error(k)
    identity = json.loads(member.identity)
    attrs.update(
        success=int(res.success),
        status=res.status,
        message=res.message,
        wall_s=res.wall_s,
        model=member.model,
        alpha=member.alpha,
        L_over_Lc=member.L_over_Lc,
        dim=identity["dim"],
        coefficients=identity["coefficients"],
        seed=member.seed,
        member_json=member.identity,
        member_key=member.key,
        member_format=MEMBER_FORMAT,
        ns_granular_version=version(),
    )
    ds.attrs.update(attrs)
    return ds


def compute_member(
    member: Member, directory: str | Path, stop_event: str | None = None
) -> xr.Dataset | None:
    """Run one member (resuming its checkpoint) and return its file's Dataset.

    Runs where it is called: in a worker, ``stop_event`` names the client's dask Event
    that stops it (the member then returns None, its checkpoint written).  Raises
    :class:`MemberBusy` when another process computes it.
    """
    model = get_model(member.model)
    config = member.configure()
    if not model.checkpoints:
        return member_dataset(member, model.run(config))
    checkpoint = Path(directory) / "checkpoints" / f"{member.name}.npz"
    checkpoint.parent.mkdir(parents=True, exist_ok=True)
    with member_lock(checkpoint.with_suffix(".lock")):
        try:
            res = model.run(config, RunControl(checkpoint=checkpoint, stop=stop_poll(stop_event)))
        except RunInterrupted:
            if stop_event is None:  # this process's own signal
                raise
            # stopped by the client, checkpoint written: no result, and nothing for dask
            # to report or retry
            return None
    return member_dataset(member, res)


# ------------------------------------------------------------------ the folder
def check_folder(root: Path, members: list[Member], *, beside: bool = False) -> None:
    """Refuse a folder that holds members of other settings (module docstring), naming
    the first setting that differs and the fix; with ``beside`` they are left alone."""
    ours = {m.name for m in members}
    others = [p for p in sorted((root / "members").glob("*.nc")) if p.stem not in ours]
    if not others or beside:
        return
    attrs = read_dataset(others[0]).attrs
    if "member_json" not in attrs:
        differs = f"{others[0].name} was written by an older member format"
    else:
        old = json.loads(str(attrs["member_json"]))
        new = _closest(members, old)
        differs = f"{others[0].name} has " + _difference(old, json.loads(new.identity))
    msg = (
        f"{root / 'members'} holds {len(others)} member(s) of other settings ({differs}); "
        f"use a new {{directory}}, or set {{beside}} to put this sweep's members beside them"
    )
    raise ParameterError(msg, "directory", "beside")


def _closest(members: list[Member], old: dict[str, Any]) -> Member:
    """The member of this sweep most like ``old`` (the same point if there is one)."""

    def distance(m: Member) -> int:
        new = json.loads(m.identity)
        return sum(new.get(k) != old.get(k) for k in ("model", "alpha", "L_over_Lc", "seed"))

    return min(members, key=distance)


def _difference(old: dict[str, Any], new: dict[str, Any]) -> str:
    """The first setting in which two identities differ, in words."""
    flat_old = {**{k: v for k, v in old.items() if k != "options"}, **old.get("options", {})}
    flat_new = {**{k: v for k, v in new.items() if k != "options"}, **new.get("options", {})}
    for key in sorted(set(flat_old) | set(flat_new)):
        if flat_old.get(key) != flat_new.get(key):
            return f"{key} {flat_old.get(key)!r}, this sweep {flat_new.get(key)!r}"
    return "the same settings"  # pragma: no cover (different hashes)


# ------------------------------------------------------------------ running them
def run_sweep(
    config: SweepConfig,
    directory: str | Path,
    *,
    scheduler: str = "local",
    workers: int = 2,
    progress: bool = False,
    beside: bool = False,
    cluster_options: dict[str, Any] | None = None,
) -> xr.Dataset:
    """Run the sweep's unfinished members and return :func:`merge` of all of them.

    ``scheduler`` is ``"local"`` (a dask LocalCluster of ``workers`` processes),
    ``"serial"`` (this process), ``"slurm"`` or ``"pbs"`` (``workers`` batch jobs of a
    dask-jobqueue cluster built from ``cluster_options``:
    :func:`~ns_granular.app.cluster.jobqueue_cluster`) or the address of a dask
    scheduler.  ``beside`` lets a
    folder that holds members of other settings take this sweep's beside them.

    Raises
    ------
    ParameterError
        On a bad setting, or a folder of other settings (before anything runs).
    SweepError
        When members failed or the scheduler was lost (the finished ones are kept).
    RunInterrupted
        On SIGINT or SIGTERM, after the running members were stopped.
    """
    from tqdm.auto import tqdm

    check_integer(workers, "workers", minimum=1)
    check_scheduler(scheduler)
    # the client's path: a worker would resolve a relative one in its own directory
    root = Path(directory).resolve()
    members = config.members()
    for member in members:  # a bad setting is refused here, before anything runs
        member.configure()
    check_folder(root, members, beside=beside)
    (root / "members").mkdir(parents=True, exist_ok=True)
    todo = [m for m in members if not (root / "members" / f"{m.name}.nc").exists()]
    logger.info("%d of %d members to run", len(todo), len(members))
    if todo:
        if len(todo) < len(members):
            logger.warning(
                "resuming: %d of %d members done in %s", len(members) - len(todo), len(members),
                root / "members",
            )  # fmt: skip
        bar = tqdm(total=len(todo), disable=not progress)
        _run(todo, root, Executor(scheduler, workers, cluster_options), bar)
    return merge(root, [m.name for m in members])


def _run(todo: list[Member], root: Path, executor: Executor, bar: Any) -> None:
    """Run ``todo``, writing each finished member; the faults as :func:`run_sweep` says."""
    scheduler = executor.scheduler
    failed: list[str] = []
    stopped = False
    try:
        for member, out in executor.map(compute_member, todo, root, key=_name):
            if isinstance(out, BaseException):
                failed.append(member.name)
                logger.error("member %s failed: %s", member.name, _one_line(out))
            else:
                write_dataset(out, root / "members" / f"{member.name}.nc")
                (root / "checkpoints" / f"{member.name}.npz").unlink(missing_ok=True)
                logger.info("finished %s", member.name)
            bar.update()
    except BaseException as exc:
        stopped = True
        lost = executor.scheduler_lost() or is_comm_error(exc)
        running = executor.stop()
        done = len(list((root / "members").glob("*.nc")))
        kept = f"{done} finished members are kept in {root / 'members'}"
        if lost:
            msg = f"the scheduler {scheduler} was lost; {kept}; rerun the same command to resume"
            raise SweepError(msg) from None
        if isinstance(exc, KeyboardInterrupt):
            signum = getattr(exc, "signum", signal.SIGINT)
            what = f"{running} running members were stopped (checkpointed where they checkpoint)"
            msg = f"{kept}; {what}; rerun the same command to resume"
            raise RunInterrupted(msg, checkpoint=None, tau=math.nan, signum=signum) from None
        raise
    else:
        lost = executor.scheduler_lost()
    finally:
        bar.close()
        executor.close(quiet=stopped)
    if lost:
        msg = f"the scheduler {scheduler} was lost; rerun the same command to resume"
        raise SweepError(msg)
    if failed:
        msg = (
            f"{len(failed)} of {len(todo)} members failed ({', '.join(failed[:3])}"
            f"{', ...' if len(failed) > 3 else ''}); the others are kept in "
            f"{root / 'members'}; rerun to retry them"
        )
        raise SweepError(msg)


def _name(member: Member) -> str:
    return member.name


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def merge(directory: str | Path, names: Iterable[str] | None = None) -> xr.Dataset:
    """Members of ``directory`` (all, or those named) as one Dataset over
    (alpha, L_over_Lc, seed).

    For a model with seeds, ``<key>_mean`` and ``<key>_sem`` over the seeds, from the
    members' standard errors ``<key>_stderr``; for a deterministic model, ``<key>_mean``
    (its value) and ``<key>_error`` (the largest numerical error bound of the point's
    members).  Unconverged members do not enter them; the attribute ``unconverged``
    lists them (JSON: alpha, L_over_Lc, seed and the member's message), and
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
    bounds = f"{VALUE_KEYS[0]}_error" in rows[0]
    suffix = "_error" if bounds else "_stderr"
    keys = [k for k in rows[0] if f"{k}{suffix}" in rows[0]]
    shape = (len(alphas), len(ratios), len(seeds))
    members = np.zeros(shape[:2], dtype=np.int64)
    unconverged = []
    data = {k: np.full(shape, np.nan) for k in keys}
    data.update({f"{k}{suffix}": np.full(shape, np.nan) for k in keys})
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
                data[f"{k}{suffix}"][idx] = float(r[f"{k}{suffix}"])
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
        spread = np.full(shape[:2], np.nan)
        for i in range(shape[0]):
            for j in range(shape[1]):
                ok = np.isfinite(data[k][i, j])
                if not ok.any():
                    continue
                if bounds:
                    mean[i, j] = float(np.mean(data[k][i, j][ok]))
                    spread[i, j] = float(np.max(data[f"{k}_error"][i, j][ok]))
                else:
                    mean[i, j], spread[i, j] = ensemble_estimate(
                        data[k][i, j][ok], data[f"{k}_stderr"][i, j][ok]
                    )
        ds[f"{k}_mean"] = (dims[:2], mean)
        ds[f"{k}_error" if bounds else f"{k}_sem"] = (dims[:2], spread)
        ds[f"{k}_count"] = (dims[:2], np.isfinite(data[k]).sum(axis=2))
    ds["members_count"] = (dims[:2], members)
    ds.attrs.update(
        model=models.pop(),
        members=len(rows),
        dim=int(rows[0]["dim"]),
        unconverged=json.dumps(unconverged),
    )
    return ds
