r"""Pseudo-arclength continuation of the free-shear branch of the 1D model in L/L_c.

The continuation starts at the discrete bifurcation point of the HCS, where the
transverse mode :math:`\tilde u_y \propto \sin k_m x` is neutral; the pitchfork's
tangent is that eigenvector with :math:`dR = 0`.  Each point gets the leading
eigenvalues of the time-dependent Jacobian :math:`\partial F/\partial z` (with u_x
perturbations), the two neutral modes (mass, translation) removed.  The discrete
problem is :mod:`ns_granular.navier_stokes.problem`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy.optimize import brentq
from tqdm.auto import tqdm

from ns_granular.core.io import annotate, metadata
from ns_granular.core.results import RunResult
from ns_granular.core.scene import Scene
from ns_granular.core.status import STATUS_INTERRUPTED, STATUS_STOPPED, STATUS_SUCCESS
from ns_granular.core.validate import ParameterError, check_alpha, check_integer, check_positive
from ns_granular.navier_stokes.problem import (
    STABILITY_TOL,
    NewtonError,
    SteadyProblem,
    newton_iterate,
)
from ns_granular.navier_stokes.schemes import DEFAULT_SCHEME, get_scheme

__all__ = ["BranchConfig", "BranchResult", "continue_branch", "critical_ratio"]

logger = logging.getLogger(__name__)

Array = NDArray[Any]
#: The observables of the last point, the result's ``values``.
LAST_POINT_KEYS = ("L_over_Lc", "A_n", "A_T", "omega_tilde", "cooling_ratio")


def critical_ratio(problem: SteadyProblem, *, bracket: tuple[float, float] = (0.9, 1.1)) -> float:
    """L/L_c where the HCS transverse mode sin(k_m x) of the discrete model is neutral.

    At the HCS the u_y block of the time Jacobian decouples; its leading eigenvalue is
    found numerically and its zero located by Brent's method.
    """
    g = problem.grid
    sl = slice(2 * g, 3 * g)
    hcs = problem.hcs()

    def lead(R: float) -> float:
        J = problem.time_jacobian(hcs, R)[sl, sl]
        return float(np.max(np.linalg.eigvals(J).real))

    return float(brentq(lead, *bracket, xtol=1e-14, rtol=1e-14))


@dataclass(frozen=True)
class BranchConfig:
    """Pseudo-arclength continuation of the shear branch in L/L_c.

    Attributes
    ----------
    scene
        The gas (alpha, d, coefficients), without a box: the branch spans boxes.
    R_from, R_to
        Range of L/L_c that is recorded.  The continuation always starts at the
        discrete bifurcation (just below one); points below ``R_from`` are computed but
        not recorded.
    scheme, grid
        Spatial discretisation and its number of points (``None``: the default).
    ds, ds_min, ds_max
        Initial, smallest and largest arclength step (rms field change), positive.
    max_points
        Budget of branch points.
    eigenvalues
        Number of leading eigenvalues stored per point.
    tol
        Max-norm of the residual at convergence of each point.

    Examples
    --------
    >>> from ns_granular import BranchConfig, Scene, continue_branch
    >>> res = continue_branch(BranchConfig(Scene(0.95, 2), R_to=1.3))
    >>> res.success, float(res.dataset["L_over_Lc"].max()) >= 1.3
    (True, True)
    """

    scene: Scene
    _: dataclasses.KW_ONLY
    R_from: float = 1.0
    R_to: float = 2.0
    scheme: str = DEFAULT_SCHEME
    grid: int | None = None
    ds: float = 0.05
    ds_min: float = 1e-4
    ds_max: float = 0.2
    max_points: int = 200
    eigenvalues: int = 4
    tol: float = 1e-11

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            msg = f"BranchConfig needs a Scene, got {self.scene!r}"
            raise ValueError(msg)
        if self.scene.has_box:
            msg = (
                f"a branch spans box sizes: give the scene without L or L_over_Lc and "
                f"set the range with R_from and R_to, got {self.scene.describe()}"
            )
            raise ValueError(msg)
        check_alpha(self.scene.alpha, inelastic=True)
        check_positive(self.R_from, "R_from")
        check_positive(self.R_to, "R_to")
        if not self.R_to > self.R_from:
            raise ParameterError(
                f"{{R_to}} must exceed {{R_from}}, got {{R_from}} {self.R_from}, "
                f"{{R_to}} {self.R_to}",
                "R_from",
                "R_to",
            )
        if self.R_to <= 1:
            raise ParameterError(
                f"the shear branch exists only above L/L_c = 1 (the bifurcation); "
                f"got {{R_to}} {self.R_to}: use {{R_to}} > 1",
                "R_to",
            )
        for name in ("ds", "ds_min", "ds_max"):
            check_positive(getattr(self, name), name)
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ParameterError(
                f"need {{ds_min}} <= {{ds}} <= {{ds_max}}, got {self.ds_min}, {self.ds}, "
                f"{self.ds_max}; raise {{ds_max}}",
                "ds_min",
                "ds",
                "ds_max",
            )
        check_integer(self.max_points, "max_points", minimum=1)
        check_integer(self.eigenvalues, "eigenvalues", minimum=1)
        scheme = get_scheme(self.scheme)
        grid = scheme.default_grid if self.grid is None else self.grid
        object.__setattr__(self, "grid", scheme.check_points(grid))

    @property
    def points(self) -> int:
        assert self.grid is not None
        return self.grid


@dataclass(kw_only=True)
class BranchResult(RunResult):
    """The branch (the common :class:`~ns_granular.core.results.RunResult`).

    ``dataset`` holds, over the point index, L_over_Lc, the observables, beta, the
    leading eigenvalues and a stability flag; ``values`` holds the last point's
    observables.

    Attributes
    ----------
    critical_ratio
        The discrete bifurcation point (L/L_c where the HCS shear mode is neutral).
    fold_at
        L/L_c of a fold where the continuation stopped, or ``None``.
    stop_reason
        ``reached`` (R_to), ``interrupted`` (Ctrl-C: the points so far are kept), or
        why the continuation ended early.
    """

    critical_ratio: float
    fold_at: float | None
    stop_reason: str = "reached"

    #: Columns of :meth:`table`.
    TABLE_KEYS = ("L_over_Lc", "A_n", "A_T", "omega_tilde", "cooling_ratio", "leading_eigenvalue")

    def summary(self) -> dict[str, Any]:
        """The configuration, the outcome and one row per point (``--json``)."""
        cfg = self.config
        return {
            "alpha": self.scene.alpha,
            "dim": self.scene.dim,
            "R_from": cfg.R_from,
            "R_to": cfg.R_to,
            "scheme": cfg.scheme,
            "grid": cfg.grid,
            "critical_ratio": self.critical_ratio,
            "fold_at": self.fold_at,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            **self.cost,
            "wall_s": self.wall_s,
            "points": self.points(),
        }

    def table(self, title: str = "") -> list[str]:
        """The branch as a text table (the CLI without ``--json``; its own title)."""
        cfg = self.config
        lines = [
            f"Shear branch, {self.scene.describe()}, {cfg.scheme} on {cfg.grid} points; "
            f"bifurcation at L/L_c = {self.critical_ratio:.10f} (discrete)",
            "  " + "".join(f"{k:>19}" for k in [*self.TABLE_KEYS, "stable"]),
        ]
        for r in self.points():
            cells = "".join(f"{r[k]:>19.10g}" for k in self.TABLE_KEYS)
            lines.append(f"  {cells}{r['stable']!s:>19}")
        return lines

    def points(self) -> list[dict[str, Any]]:
        """One dictionary per recorded point (the CLI's JSON rows)."""
        ds = self.dataset
        keys = [str(k) for k in ds.data_vars if ds[k].dims == ("point",)]
        rows = []
        for i in range(ds.sizes["point"]):
            row = {k: ds[k].values[i].item() for k in keys}
            row["leading_eigenvalue"] = float(ds["eig_real"].values[i, 0])
            rows.append(row)
        return rows


class _ArclengthStepper:
    """Pseudo-arclength steps along the shear branch of one discrete problem.

    The unknowns are ``Z = (fields, m, c, R)``; the arclength metric weights the fields
    1/N (rms changes) and m, c and R one.
    """

    def __init__(self, problem: SteadyProblem, config: BranchConfig) -> None:
        self.problem = problem
        self.config = config
        nf = problem.size
        self.w = np.ones(nf + 3)
        self.w[:nf] = 1.0 / problem.grid
        self.e_R = np.zeros(nf + 3)
        self.e_R[-1] = 1.0

    def start(self, R_c: float) -> tuple[Array, Array]:
        """The bifurcation point and the pitchfork's tangent: the critical eigenvector
        sin(k_m x) in u_y, with dR = 0."""
        g = self.problem.grid
        v = np.zeros(self.problem.size + 3)
        v[2 * g : 3 * g] = math.sqrt(2) * np.sin(2 * math.pi * (np.arange(g) + 0.5) / g)
        v /= math.sqrt(v @ (self.w * v))
        return np.concatenate([self.problem.hcs(), [0.0, 0.0, R_c]]), v

    def step(self, Z: Array, tangent: Array, ds: float, *, land: bool) -> tuple[Array, list]:
        """Newton from the predictor ``Z + ds tangent`` onto the arclength condition, or
        (``land``) onto R = R_to."""
        prob, w, R_to = self.problem, self.w, self.config.R_to

        def residual(Zc: Array) -> Array:
            last = Zc[-1] - R_to if land else (w * tangent) @ (Zc - Z) - ds
            return np.concatenate([prob.residual(Zc[:-1], Zc[-1]), [last]])

        def jacobian(Zc: Array) -> Array:
            row = self.e_R if land else w * tangent
            return np.vstack([prob.jacobian(Zc[:-1], Zc[-1], with_R=True), row[None, :]])

        pred = Z + ds * tangent
        return newton_iterate(
            residual,
            jacobian,
            pred,
            tol=self.config.tol,
            max_iter=12,
            what=f"continuation step at L/L_c ~ {pred[-1]:.5g}",
        )

    def tangent(self, Z: Array, previous: Array) -> Array:
        """The null vector of [G_z G_R] at ``Z``, oriented along the previous tangent."""
        Jz = self.problem.jacobian(Z[:-1], Z[-1], with_R=True)
        t = np.linalg.solve(np.vstack([Jz, (self.w * previous)[None, :]]), self.e_R)
        return t / math.sqrt(t @ (self.w * t))

    def point(self, Z: Array, tangent: Array, residual: float) -> dict[str, Any]:
        """The recorded row of a branch point: observables, eigenvalues, stability."""
        R = float(Z[-1])
        fields = Z[: self.problem.size]
        obs, beta = self.problem.observables(fields, R)
        ev = self.problem.leading_eigenvalues(fields, R, self.config.eigenvalues)
        return {
            "L_over_Lc": R,
            **obs.as_dict(),
            "beta": beta,
            "residual": residual,
            "eig_real": ev.real,
            "eig_imag": ev.imag,
            "stable": bool(ev[0].real < STABILITY_TOL),
            "tangent_R": float(tangent[-1]),
        }


def continue_branch(config: BranchConfig, *, progress: bool = False) -> BranchResult:
    """Follow the free-shear branch from its bifurcation to ``R_to`` (or a fold or end).

    Records the points from ``R_from`` on.  ``success`` is false (status
    :data:`~ns_granular.core.status.STATUS_STOPPED`) when the continuation ended
    before ``R_to`` (a fold, the point budget or a step below ``ds_min``).
    """
    t0 = time.perf_counter()
    scene = config.scene
    prob = SteadyProblem.for_scene(scene, config.points, scheme=config.scheme)
    R_c = critical_ratio(prob)
    stepper = _ArclengthStepper(prob, config)
    Z, tangent = stepper.start(R_c)
    ds = config.ds
    points: list[dict[str, Any]] = []
    computed = 0
    fold: float | None = None
    stop = "reached R_to"
    interrupted = False
    bar = tqdm(
        total=config.R_to - R_c,
        disable=not progress,
        desc="branch",
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}{postfix}",
    )
    try:
        while computed < config.max_points:
            land = Z[-1] + ds * tangent[-1] > config.R_to and computed > 0
            try:
                Z_new, hist = stepper.step(Z, tangent, ds, land=land)
            except NewtonError:
                ds /= 2
                if ds < config.ds_min:
                    stop = f"step below ds_min at L/L_c = {Z[-1]:.6g}"
                    logger.warning("continuation stopped: %s", stop)
                    break
                continue
            Z, tangent = Z_new, stepper.tangent(Z_new, tangent)
            R = float(Z[-1])
            computed += 1
            bar.update(max(0.0, min(R, config.R_to) - R_c - bar.n))
            bar.set_postfix_str(f"L/L_c {R:.4f} of {config.R_to:g}, {computed} points")
            folded = tangent[-1] < 0 and computed > 1  # dR/ds changed sign: a fold
            next_ds = min(config.ds_max, ds * (1.5 if len(hist) <= 4 else 0.7))
            if R < config.R_from and not folded:
                ds = next_ds
                continue
            points.append(stepper.point(Z, tangent, hist[-1]))
            if folded:
                logger.warning("the branch folds at L/L_c ~ %.6g; continuation stops there", R)
                fold = R
                stop = f"fold at L/L_c ~ {R:.6g}"
                break
            if land or R >= config.R_to:
                break
            ds = next_ds
        else:
            stop = f"point budget max_points = {config.max_points} used up"
    except KeyboardInterrupt:  # keep the points computed so far
        interrupted = True
        stop = f"interrupted (Ctrl-C) after {len(points)} points"
    bar.close()
    if interrupted and not points:
        raise KeyboardInterrupt
    if not points:
        msg = (
            f"continuation recorded no branch point in [{config.R_from}, {config.R_to}] "
            f"({stop}); reduce ds_max or widen the range"
        )
        raise NewtonError(msg)
    return _branch_result(config, points, R_c, fold, stop, interrupted, computed, t0)


def _branch_result(
    config: BranchConfig,
    points: list[dict[str, Any]],
    R_c: float,
    fold: float | None,
    stop: str,
    interrupted: bool,
    computed: int,
    t0: float,
) -> BranchResult:
    """The result of a continuation that recorded ``points``."""
    wall_s = time.perf_counter() - t0
    ds_out = _branch_dataset(config, points, R_c, wall_s)
    ds_out.attrs["fold_at"] = "none" if fold is None else fold
    done = points[-1]["L_over_Lc"] >= config.R_to * (1 - 1e-12)
    return BranchResult(
        scene=config.scene,
        config=config,
        status=STATUS_INTERRUPTED if interrupted else (STATUS_SUCCESS if done else STATUS_STOPPED),
        message=stop,
        values={k: points[-1][k] for k in LAST_POINT_KEYS},
        errors={},
        wall_s=wall_s,
        cost={"points": len(points), "computed_points": computed},
        dataset=ds_out,
        extra={"critical_ratio": R_c, "fold_at": fold},
        critical_ratio=R_c,
        fold_at=fold,
        stop_reason="interrupted" if interrupted else ("reached" if done else stop),
    )


def _branch_dataset(
    config: BranchConfig, points: list[dict[str, Any]], R_c: float, wall_s: float
) -> xr.Dataset:
    idx = np.arange(len(points))
    scalar_keys = [
        k
        for k, v in points[0].items()
        if not isinstance(v, np.ndarray) and k not in ("direction", "state")
    ]
    data: dict[str, Any] = {k: ("point", np.array([p[k] for p in points])) for k in scalar_keys}
    data["state"] = ("point", np.array([p["state"] for p in points]))
    for k in ("eig_real", "eig_imag"):
        data[k] = (("point", "mode"), np.array([p[k] for p in points]))
    ds = xr.Dataset(data, coords={"point": idx})
    ds.attrs.update(metadata(config, critical_ratio=R_c, wall_s=wall_s, points=len(points)))
    annotate(ds)
    return ds
