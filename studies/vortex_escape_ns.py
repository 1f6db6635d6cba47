"""How long the two-vortex state lives in 2D Navier-Stokes, against the DSMC's residence
times (the paper's first open question, Sec. V).

The Fig. 1 box (alpha 0.95, L = 39 lambda, hard disks) starts from the symmetric
two-vortex flow :math:`\\mathbf u = a\\,(\\sin k_m y, \\sin k_m x)` with
:math:`a = \\tilde\\omega` of the paper (thermal units) and an antisymmetric
perturbation of relative size epsilon, :math:`u_x (1 + \\epsilon)`,
:math:`u_y (1 - \\epsilon)`, at uniform density and temperature.  The spectral 2D
equations (``evolve --geometry 2d``) run until one shear mode's amplitude exceeds the
other's by ``ESCAPE_RATIO`` (3, as in ``studies/vortex_residence.py``): the escape time
:math:`s_e(\\epsilon)`, interpolated between snapshots.  If the symmetric state is a
saddle with unstable rate :math:`\\lambda`, :math:`s_e = s_0 + \\ln(1/\\epsilon)/\\lambda`;
``compute`` fits :math:`\\lambda` on the epsilons at or below ``LINEAR_EPSILON`` (on two
grids, whose difference is the grid's error), and ``compare`` predicts the DSMC's
residence time for the asymmetry that its particle number sets,
:math:`\\epsilon_N = \\sqrt{2/N}/a` (the standard deviation of a measured mode
amplitude, relative), with :math:`\\tau \\approx (2+d)s/2` collisions per particle.

Commands::

    python studies/vortex_escape_ns.py compute     # about a minute
    python studies/vortex_escape_ns.py compare     # seconds: against the DSMC's seeds
    python studies/vortex_escape_ns.py plot        # seconds: the figure

Data: ``docs/data/vortex_escape_ns.json`` (escape times by grid and epsilon, the fitted
rates); ``compare`` and ``plot`` read ``docs/data/vortex_residence``
(``studies/vortex_residence.py``); figure ``docs/figures/fig_vortex_escape.png``: the
escape time against epsilon, with the DSMC's residence times at its epsilon_N.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from ns_granular.core.io import provenance, write_json
from ns_granular.core.scene import GivenState, Scene
from ns_granular.navier_stokes.evolve import EvolveConfig, evolve
from ns_granular.navier_stokes.steady_2d import vortex_flow

ALPHA = 0.95
PAPER_L = 39.0
EPSILONS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
#: The linear regime: the fit of the rate uses the epsilons at or below this.
LINEAR_EPSILON = 1e-2
GRIDS = (15, 21)
ESCAPE_RATIO = 3.0
SNAPSHOT_S = 1.0
S_MAX = 600.0
OUT = Path("docs/data/vortex_escape_ns.json")
DSMC = Path("docs/data/vortex_residence")
FIGURE = Path("docs/figures/fig_vortex_escape.png")
FIGURE_FILES = ("fig_vortex_escape.png",)
#: Collisions per particle per unit s, as ``compare`` converts (exact only in the HCS).
TAU_PER_S = (2 + 2) / 2


def scene() -> Scene:
    return Scene(ALPHA, 2, L=PAPER_L)


def escape_time(epsilon: float, grid: int, s_max: float = S_MAX) -> float | None:
    """The escape time in s from the vortex with antisymmetric perturbation epsilon."""
    base = scene()
    k = base.k_m
    start = vortex_flow(base, grid, epsilon)
    run = EvolveConfig(
        base.with_initial(GivenState(state=start)),
        geometry="2d",
        grid=grid,
        s_max=s_max,
        snapshot_interval=SNAPSHOT_S,
        steady_tol=1e-13,  # the shear state itself ends the run
    )
    ds = evolve(run).dataset
    snaps, s = ds["snapshots"].values, ds["snapshot_s"].values
    xs = (np.arange(snaps.shape[2]) + 0.5) * base.l_M / snaps.shape[2]
    wave = np.exp(1j * k * xs)
    a_x = 2 * np.abs(np.mean(snaps[:, 2] * wave[None, :, None], axis=(1, 2)))
    a_y = 2 * np.abs(np.mean(snaps[:, 1] * wave[None, None, :], axis=(1, 2)))
    log_ratio = np.log(np.maximum(a_x, a_y) / np.minimum(a_x, a_y))
    hit = np.flatnonzero(log_ratio >= math.log(ESCAPE_RATIO))
    if not hit.size or hit[0] == 0:
        return None
    i = hit[0]  # linear interpolation of ln(ratio) between the snapshots around it
    f = (math.log(ESCAPE_RATIO) - log_ratio[i - 1]) / (log_ratio[i] - log_ratio[i - 1])
    return float(s[i - 1] + f * (s[i] - s[i - 1]))


def fit_rate(epsilons: list[float], times: list[float]) -> tuple[float, float]:
    """The unstable rate lambda and s_0 of s_e = s_0 + ln(1/epsilon)/lambda (least
    squares on the linear regime)."""
    keep = [(e, t) for e, t in zip(epsilons, times, strict=True) if e <= LINEAR_EPSILON]
    ln_inv = np.array([math.log(1 / e) for e, _ in keep])
    t = np.array([t for _, t in keep])
    slope, s0 = np.polyfit(ln_inv, t, 1)
    return float(1 / slope), float(s0)


def compute(out: Path, grids: tuple[int, ...], epsilons: tuple[float, ...]) -> dict[str, Any]:
    rows: dict[str, Any] = {}
    for grid in grids:
        times = [escape_time(e, grid) for e in epsilons]
        logging.info("grid %d: escape s %s", grid, times)
        done = [(e, t) for e, t in zip(epsilons, times, strict=True) if t is not None]
        rate, s0 = fit_rate([e for e, _ in done], [t for _, t in done])
        rows[str(grid)] = {"epsilon": list(epsilons), "escape_s": times, "rate": rate, "s0": s0}
    base = scene()
    rates = [r["rate"] for r in rows.values()]
    payload = {
        "alpha": ALPHA,
        "L": PAPER_L,
        "L_over_Lc": base.ratio(),
        "escape_ratio": ESCAPE_RATIO,
        "grids": rows,
        "rate": rates[-1],
        "rate_grid_error": abs(rates[-1] - rates[0]) if len(rates) > 1 else None,
        "hcs_shear_rate": base.shear_rate,
        **provenance("studies/vortex_escape_ns.py compute"),
    }
    write_json(out, payload)
    return payload


def compare(data: Path, dsmc: Path) -> dict[str, Any]:
    """The DSMC's residence times against the saddle's escape from epsilon_N."""
    ns = json.loads(data.read_text())
    seeds = [json.loads(p.read_text()) for p in sorted(dsmc.glob("seed_*.json"))]
    taus = np.array([r["residence_tau"] for r in seeds if r["residence_tau"] is not None])
    particles = seeds[0]["settings"]["particles"]
    a = scene().theory("paper").omega_tilde
    epsilon_n = math.sqrt(2 / particles) / a
    fine = ns["grids"][max(ns["grids"], key=int)]
    predicted_s = fine["s0"] + math.log(1 / epsilon_n) / fine["rate"]
    tau_per_s = TAU_PER_S
    return {
        "rate_per_s": ns["rate"],
        "rate_over_hcs_shear_rate": ns["rate"] / ns["hcs_shear_rate"],
        "epsilon_N": epsilon_n,
        "predicted_residence_tau": predicted_s * tau_per_s,
        "dsmc_seeds": int(taus.size),
        "dsmc_median_tau": float(np.median(taus)),
        "dsmc_quartiles_tau": [float(q) for q in np.percentile(taus, [25, 75])],
    }


def plot(data: Path, dsmc: Path, png: Path) -> None:
    """Escape time (collisions per particle) against epsilon: Navier-Stokes on each grid
    with its fit, and the DSMC's residence times, one point per seed, at epsilon_N."""
    import matplotlib.pyplot as plt

    from ns_granular.app.plotting import save_figure

    ns = json.loads(data.read_text())
    cmp = compare(data, dsmc)
    seeds = [json.loads(p.read_text()) for p in sorted(dsmc.glob("seed_*.json"))]
    taus = np.array([r["residence_tau"] for r in seeds if r["residence_tau"] is not None])
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(11, 4.2), width_ratios=(2, 1))
    grids = sorted(ns["grids"].items(), key=lambda kv: int(kv[0]))
    for (grid, row), marker in zip(grids, "ox", strict=False):
        eps = np.array(row["epsilon"])
        s_e = np.array([np.nan if t is None else t for t in row["escape_s"]])
        ax.semilogx(eps, TAU_PER_S * s_e, marker, label=f"Navier-Stokes, {grid} points")
    fine = ns["grids"][max(ns["grids"], key=int)]
    line = np.logspace(-7, -0.5, 50)
    fit = TAU_PER_S * (fine["s0"] + np.log(1 / line) / fine["rate"])
    ax.semilogx(
        line, fit, "k-", lw=0.8, label=f"s0 + ln(1/eps)/lambda, lambda {fine['rate']:.4f}/s"
    )
    jitter = cmp["epsilon_N"] * np.exp(0.08 * np.random.default_rng(0).standard_normal(taus.size))
    ax.semilogx(jitter, taus, "C3.", label=f"DSMC, {taus.size} seeds (at epsilon_N)")
    ax.set(xlabel="antisymmetric perturbation epsilon", ylabel="escape (collisions per particle)")
    ax.legend(fontsize=8)
    hist.hist(taus, bins=8, color="C3", alpha=0.7, label="DSMC residence")
    hist.axvline(cmp["predicted_residence_tau"], color="k", label="Navier-Stokes from epsilon_N")
    hist.set(xlabel="residence (collisions per particle)", ylabel="seeds")
    hist.legend(fontsize=8)
    fig.suptitle(f"The two-vortex saddle's lifetime, alpha {ns['alpha']}, L = {ns['L']:g} lambda")
    save_figure(fig, png)
    logging.info("wrote %s", png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="escape times over epsilon, the fitted rate")
    c.add_argument("--out", type=Path, default=OUT)
    c.add_argument("--grids", type=int, nargs="+", default=list(GRIDS))
    c.add_argument("--epsilons", type=float, nargs="+", default=list(EPSILONS))
    m = sub.add_parser("compare", help="against the DSMC's residence times")
    m.add_argument("--data", type=Path, default=OUT)
    m.add_argument("--dsmc", type=Path, default=DSMC)
    f = sub.add_parser("plot", help="the figure")
    f.add_argument("--data", type=Path, default=OUT)
    f.add_argument("--dsmc", type=Path, default=DSMC)
    f.add_argument("--png", type=Path, default=FIGURE)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        out = compute(args.out, tuple(args.grids), tuple(args.epsilons))
        print(json.dumps({k: out[k] for k in ("rate", "rate_grid_error", "hcs_shear_rate")}))
    elif args.cmd == "plot":
        plot(args.data, args.dsmc, args.png)
    else:
        print(json.dumps(compare(args.data, args.dsmc), indent=1))


if __name__ == "__main__":
    main()
