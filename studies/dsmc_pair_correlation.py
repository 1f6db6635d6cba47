r"""Why close collision partners bias the DSMC's homogeneous cooling: pair correlations.

The ``nearest`` collision scheme cools less per collision than event-driven MD (README,
"Collision partners").  This study measures the suspected cause directly: the velocity
correlation :math:`\rho = \langle v_i\cdot v_j\rangle/\langle v^2\rangle` of the pairs
each scheme draws as candidates, and the change of the energy lost per collision that
those correlations imply, :math:`\sum|g|^3/\sum|g|` over the candidates against
independent pairs (:func:`dsmc.samplers.pair_correlations`, on the state after each
step), in the HCS of hard spheres (box of 10 lambda, cells of one lambda, tau 300).
It sets that figure against the measured bias of d ln T / d tau relative to MD.

Settings: both schemes at alpha = 0.8 with dt 0.15 and 0.05 t_mf and 30 per cell; the
``cell`` scheme at 15 and 10 per cell (smaller pools of partners; fewer than 10 are
refused) and ``nearest`` at 60 (a denser gas); and the elastic gas (alpha = 1), whose
collisions create no such correlation (for equal masses the gain of
:math:`v_i\cdot v_j` in a collision is the energy it dissipates).  Last, the DSMC
defaults' small cells (0.16 lambda, dt 0.09; and the earlier 0.15 lambda, dt 0.075)
at 10 and 30 per cell, alpha 0.8 and 0.9, in a box of 4 lambda, where 10 per cell
cool 0.2% faster than MD at alpha 0.8 (README, "The HCS in small cells"); and there,
at 10 per cell, the two roundings of the cells' candidate numbers (``carry``, the
DSMC's default, and ``random``) against the time step, down to dt 0.015, and random
rounding at dt 0.03 in cells of 0.19 lambda; and Poisson numbers of candidates
(``poisson``) at dt 0.09 and 0.03.  Each setting runs
several seeds (more at fewer particles per cell), and the error bars are the
seed-to-seed scatter over the square root of the number of seeds.

Each finished run is appended to the output file atomically, so an interrupted
computation resumes where it stopped.

Expected runtime: about 80 minutes (one core; the small cells at 30 per cell take
a third of it).

Commands::

    python studies/dsmc_pair_correlation.py compute --out docs/data/pair_correlation.nc
    python studies/dsmc_pair_correlation.py report docs/data/pair_correlation.nc
    python studies/dsmc_pair_correlation.py compute --quick --out out/pc.nc   # smoke
"""

from __future__ import annotations

import argparse
import logging
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from dsmc.core import DSMCConfig
from dsmc.run import HCS_TRANSIENT_TAU, MD_HCS, run_hcs
from dsmc.samplers import PairSampler
from ns_granular.core.io import append_dataset, metadata, read_dataset
from ns_granular.core.scene import Scene

#: Rounding of the stored rows that name none (they were run before the choice existed).
UNLABELLED_ROUNDING = "carry"

#: HCS runs: hard spheres in a box of 10 lambda (below L_c for alpha >= 0.8).
BOX, DIM = 10.0, 3
#: Distance bins of the pair correlation, over [0, sqrt(3)] cell lengths.
BINS = 8
#: Seeds at 30 per cell in cells of one lambda (30000 particles); a setting with fewer
#: particles runs proportionally more seeds, for about the same particle-steps.
SEEDS_AT_30 = 4
STUDY = "dsmc_pair_correlation"
PARTICLES_AT_30 = 30_000


@dataclass(frozen=True)
class Setting:
    """One HCS setting of the study."""

    scheme: str
    alpha: float
    dt: float
    per_cell: int
    cell: float = 1.0
    #: Box side in lambda: small cells run in a smaller box (fewer particles a seed).
    box: float = BOX
    #: Fewest seeds: the seed scatter needs a few, however many particles a seed has.
    min_seeds: int = 2
    #: Rounding of the cells' candidate numbers (``DSMCConfig.rounding``): the study's
    #: first runs carried the fraction, the DSMC's default.
    rounding: str = UNLABELLED_ROUNDING

    @property
    def key(self) -> tuple[str, float, float, int, float, float, str]:
        return (
            self.scheme, round(self.alpha, 6), round(self.dt, 6), self.per_cell,
            round(self.cell, 6), round(self.box, 6), self.rounding,
        )  # fmt: skip

    @property
    def particles(self) -> int:
        return self.per_cell * round(self.box / self.cell) ** DIM

    def seeds(self, seeds_at_30: int) -> int:
        return max(self.min_seeds, round(seeds_at_30 * PARTICLES_AT_30 / self.particles))


SETTINGS = (
    Setting("cell", 0.8, 0.15, 30),
    Setting("cell", 0.8, 0.05, 30),
    Setting("cell", 0.8, 0.15, 10),
    Setting("cell", 0.8, 0.15, 15),
    Setting("cell", 0.8, 0.15, 10, cell=0.5),
    Setting("nearest", 0.8, 0.15, 30),
    Setting("nearest", 0.8, 0.05, 30),
    Setting("nearest", 0.8, 0.15, 60),
    Setting("cell", 1.0, 0.15, 30),
    Setting("nearest", 1.0, 0.15, 30),
    # the DSMC defaults' small cells (and the earlier defaults, 0.15 lambda and dt
    # 0.075), at 10 and 30 per cell and at a third of the time step
    *(Setting("cell", a, 0.09, n, cell=0.16, box=4.0, min_seeds=4) for a in (0.8, 0.9)
      for n in (10, 30)),
    Setting("cell", 0.8, 0.03, 10, cell=0.16, box=4.0, min_seeds=4),
    Setting("cell", 0.8, 0.075, 10, cell=0.15, box=4.0, min_seeds=4),
    # the rounding of the candidate numbers: carrying the fraction keeps 10 per cell
    # 0.2% fast down to the smallest time step, random rounding converges with dt
    Setting("cell", 0.8, 0.015, 10, cell=0.16, box=4.0, min_seeds=2),
    *(Setting("cell", 0.8, dt, 10, cell=0.16, box=4.0, min_seeds=4, rounding="random")
      for dt in (0.09, 0.045, 0.03, 0.015)),
    Setting("cell", 0.9, 0.09, 10, cell=0.16, box=4.0, min_seeds=4, rounding="random"),
    # 10 per cell at a third of the default time step in larger cells: the HCS within
    # MD's error (the viscosity is not: +1.5%, studies/dsmc_viscosity.py)
    *(Setting("cell", a, 0.03, 10, cell=0.19, box=4.0, min_seeds=4, rounding="random")
      for a in (0.8, 0.9)),
    # Poisson numbers of candidates: the free flights of the Boltzmann gas within
    # 0.6% at 10 per cell (benchmarks/dsmc_free_flights.py); does the HCS follow?
    *(Setting("cell", 0.8, dt, 10, cell=0.16, box=4.0, min_seeds=4, rounding="poisson")
      for dt in (0.09, 0.03)),
    Setting("cell", 0.9, 0.09, 10, cell=0.16, box=4.0, min_seeds=4, rounding="poisson"),
)  # fmt: skip


def _append(path: Path, row: dict[str, object], by_distance: np.ndarray) -> None:
    """Add one run to the table at ``path`` (atomic rewrite)."""
    data = {
        k: ("run", np.array([v], dtype=object if isinstance(v, str) else float))
        for k, v in row.items()
    }
    data["rho_by_distance"] = (("run", "distance_bin"), by_distance[None, :])
    edges = np.linspace(0.0, np.sqrt(DIM), BINS + 1)
    new = xr.Dataset(data, coords={"distance_bin": 0.5 * (edges[1:] + edges[:-1])})
    new["distance_bin"].attrs["long_name"] = "pair distance over the cell side (bin centre)"
    # the code version and command line of the last run appended
    append_dataset(new, path, "run", metadata(None, dim=DIM, study=STUDY))


def _boxes(ds: xr.Dataset) -> np.ndarray:
    """Each run's box side (runs filed before boxes varied have none: BOX)."""
    if "box" not in ds:
        return np.full(ds.sizes["run"], BOX)
    return np.nan_to_num(ds["box"].values.astype(float), nan=BOX)


def _roundings(ds: xr.Dataset) -> np.ndarray:
    """Each run's candidate rounding (runs filed before it was a choice carried)."""
    if "rounding" not in ds:
        return np.full(ds.sizes["run"], UNLABELLED_ROUNDING, dtype=object)
    return np.array([UNLABELLED_ROUNDING if r in ("", "nan") else r for r in
                     ds["rounding"].values.astype(str)], dtype=object)  # fmt: skip


def _done(path: Path) -> set[tuple]:
    if not path.exists():
        return set()
    ds = read_dataset(path)
    cols = [ds[k].values for k in ("scheme", "alpha", "dt", "per_cell", "cell")]
    return {
        (str(s), round(float(a), 6), round(float(d), 6), int(p), round(float(c), 6),
         round(float(b), 6), str(r), int(k))
        for s, a, d, p, c, b, r, k in zip(
            *cols, _boxes(ds), _roundings(ds), ds["seed"].values, strict=True
        )
    }  # fmt: skip


def run_one(setting: Setting, seed: int, tau: float) -> tuple[dict[str, object], np.ndarray]:
    """One HCS run with pair sampling: its row and its correlation against distance."""
    cfg = DSMCConfig(
        Scene(setting.alpha, DIM, L=setting.box),
        setting.particles,
        cell_size=setting.cell,
        dt=setting.dt,
        seed=seed,
        collisions=setting.scheme,
        rounding=setting.rounding,
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # coarse cells and few per cell are the point
        h = run_hcs(cfg, tau, samplers=[PairSampler(bins=BINS)])
    ds = h.dataset
    names = ["rho_cell", "rho_nearest", "dissipation_cell", "dissipation_nearest"]
    pairs = ds[[*names, "pair_count", "rho_by_distance"]].dropna(
        "tau", how="all", subset=["rho_cell"]
    )
    pairs = pairs.where(pairs["tau"] >= HCS_TRANSIENT_TAU, drop=True)
    count = pairs["pair_count"].sum("tau")
    by_distance = (pairs["rho_by_distance"].fillna(0.0) * pairs["pair_count"]).sum("tau") / count
    row: dict[str, object] = {
        "scheme": setting.scheme,
        "alpha": setting.alpha,
        "dt": setting.dt,
        "per_cell": setting.per_cell,
        "cell": setting.cell,
        "box": setting.box,
        "rounding": setting.rounding,
        "seed": seed,
        "dlnT_dtau": h.dlnT_dtau,
        "dlnT_dtau_stderr": h.dlnT_dtau_stderr,
        "a2": h.a2,
        "a2_stderr": h.a2_stderr,
        **{name: float(pairs[name].mean()) for name in names},
        "mcs_over_lambda": h.extra["mcs_over_lambda"],
        "particle_steps": h.cost["particle_steps"],
        "wall_s": time.perf_counter() - t0,
    }
    return row, by_distance.values


def compute(settings: tuple[Setting, ...], seeds_at_30: int, tau: float, out: str) -> None:
    path = Path(out)
    done = _done(path)
    for setting in settings:
        for seed in range(1, 1 + setting.seeds(seeds_at_30)):
            if (*setting.key, seed) in done:
                continue
            row, by_distance = run_one(setting, seed, tau)
            _append(path, row, by_distance)
            logging.info("%s", row)
    report(out)


def summarise(path: str) -> list[dict[str, float | str]]:
    """Per setting: seed means and their standard errors, the candidates' rho, and the
    cooling bias against MD (relative, with MD's error added in quadrature)."""
    ds = read_dataset(path)
    ds["box"] = ("run", _boxes(ds))
    ds["rounding"] = ("run", _roundings(ds).astype(str))
    rows: list[dict[str, float | str]] = []
    names = ("scheme", "alpha", "dt", "per_cell", "cell", "box", "rounding")
    columns = zip(*(ds[k].values for k in names), strict=True)
    keys = sorted({(str(s), float(a), float(d), int(p), float(c), float(b), str(r))
                   for s, a, d, p, c, b, r in columns})  # fmt: skip
    for scheme, alpha, dt, per_cell, cell, box, rounding in keys:
        sel = (
            (ds["scheme"] == scheme)
            & (ds["alpha"] == alpha)
            & (ds["dt"] == dt)
            & (ds["per_cell"] == per_cell)
            & (ds["cell"] == cell)
            & (ds["box"] == box)
            & (ds["rounding"] == rounding)
        )
        part = ds.where(sel, drop=True)
        k = part.sizes["run"]

        def mean_err(name: str, part: xr.Dataset = part, k: int = k) -> tuple[float, float]:
            v = part[name].values.astype(float)
            return float(v.mean()), float(v.std(ddof=1) / np.sqrt(k)) if k > 1 else np.nan

        pool = "nearest" if scheme == "nearest" else "cell"
        rho, rho_err = mean_err(f"rho_{pool}")
        loss, loss_err = mean_err(f"dissipation_{pool}")
        slope, slope_err = mean_err("dlnT_dtau")
        a2, a2_err = mean_err("a2")
        row: dict[str, float | str] = {
            "scheme": scheme,
            "alpha": alpha,
            "dt": dt,
            "per_cell": per_cell,
            "cell": cell,
            "box": box,
            "rounding": rounding,
            "seeds": k,
            "rho_candidates": rho,
            "rho_candidates_err": rho_err,
            "predicted_bias": loss,
            "predicted_bias_err": loss_err,
            "dlnT_dtau": slope,
            "dlnT_dtau_err": slope_err,
            "a2": a2,
            "a2_err": a2_err,
            "bias": np.nan,
            "bias_err": np.nan,
        }
        md = MD_HCS.get(round(alpha, 6))
        if md is not None:
            row["bias"] = slope / md[0] - 1
            row["bias_err"] = float(np.hypot(slope_err / md[0], slope * md[1] / md[0] ** 2))
        rows.append(row)
    return rows


def report(path: str) -> None:
    print(
        "| scheme | rounding | alpha | dt / t_mf | cell / lambda | box / lambda | per cell "
        "| seeds | rho of candidates | cooling per collision vs MD | predicted from the "
        "candidates | a2 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in summarise(path):
        bias = (
            "(no MD: elastic)"
            if np.isnan(float(r["bias"]))
            else f"{float(r['bias']):+.2%} +- {float(r['bias_err']):.2%}"
        )
        print(
            f"| {r['scheme']} | {r['rounding']} | {float(r['alpha']):.2f} | {float(r['dt']):g} | "
            f"{float(r['cell']):.2f} | {float(r['box']):g} | {int(r['per_cell'])} | "
            f"{int(r['seeds'])} | "
            f"{float(r['rho_candidates']):+.4f} +- {float(r['rho_candidates_err']):.4f} | "
            f"{bias} | {float(r['predicted_bias']):+.2%} +- "
            f"{float(r['predicted_bias_err']):.2%} | "
            f"{float(r['a2']):.4f} +- {float(r['a2_err']):.4f} |"
        )


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--seeds", type=int, default=SEEDS_AT_30, help="seeds at 30 per cell")
    c.add_argument("--tau", type=float, default=300.0)
    c.add_argument("--quick", action="store_true", help="tiny settings (smoke test)")
    c.add_argument("--out", default="docs/data/pair_correlation.nc")
    q = sub.add_parser("report")
    q.add_argument("path")
    args = p.parse_args(argv)
    if args.step == "report":
        report(args.path)
        return
    settings = SETTINGS
    if args.quick:
        settings = (Setting("cell", 0.8, 0.15, 30), Setting("nearest", 0.8, 0.15, 30))
        args.seeds, args.tau = 2, 25.0
    compute(settings, args.seeds, args.tau, args.out)


if __name__ == "__main__":
    main()
