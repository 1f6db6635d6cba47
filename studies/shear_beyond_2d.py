"""Beyond the 2D stability boundary: the modulated shear state of 2D Navier-Stokes
against the DSMC (the paper's second open question, Sec. V; alpha 0.95, square box).

Past L/L_c 1.568 the 1D shear state loses its stability to an oscillatory m = 1 mode
along the bands (``studies/shear_stability_2d.py``).  For each L/L_c of ``RATIOS``:

* **linear**: the leading eigenvalue of the m = 1 block
  (:func:`ns_granular.navier_stokes.steady_2d.band_spectrum`), its rate and frequency
  per collision per particle, converted with :math:`d\\tau/ds = \\frac{2+d}{2}
  \\langle\\tilde n^2\\sqrt{\\tilde T}\\rangle` of the 1D state (each particle's
  collision frequency, :math:`\\propto n\\sqrt T`, averaged over the particles; the
  HCS's :math:`\\tau = (2+d)s/2` has the factor one);
* **2D Navier-Stokes** (``evolve --geometry 2d``, RK4, ``GRID`` points) from the 1D
  state plus noise, independent normal deviates of size ``EPSILON`` at every point and
  field (one run per seed of ``SEEDS``), to ``S_MAX``.  Noise, as in the DSMC, starts both of the
  block's waves, the one travelling up the bands and the one travelling down (its
  eigenvalues :math:`\\lambda` and :math:`\\bar\\lambda`); a start along one
  eigenvector would start one wave only, and keep it alone.  Recorded: the density
  modes at the wave vectors
  :math:`(jk_m, k_m)`, j = -1, 0, 1, :math:`d_j = \\langle\\tilde n e^{ik_m(jx+y)}\\rangle`,
  the same as the DSMC's :math:`\\langle e^{ik_m(jx_i+y_i)}\\rangle` over its particles;
* **the DSMC** seeds of ``studies/shear_boundary_dsmc.py`` (those that recorded the
  density modes).

From each: the growth rate of the band modulation (the DSMC's measure: the density
and flow modes at those wave vectors, the flow over :math:`\\sqrt{\\langle v^2\\rangle}`,
:math:`v^2 = u^2 + dT` in Navier-Stokes; a straight-line fit of its logarithm where it
lies between ``GROWTH_WINDOW`` times its least value and a fraction of its late value),
the late density modulation
:math:`\\sqrt{\\sum_j|d_j|^2}` (median over the last ``LATE_TAU``), the period of
:math:`d_1` (the peak of its spectrum over the run's second half), and
how much of the oscillation travels along the bands (``oscillation``: one for a
travelling wave, zero for a standing one).

Commands::

    python studies/shear_beyond_2d.py compute      # about a minute
    python studies/shear_beyond_2d.py table        # seconds: with the DSMC seeds

Data: ``docs/data/shear_beyond_2d.json``; the DSMC's in ``docs/data/shear_boundary_dsmc``.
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
from ns_granular.navier_stokes.initial import fields_from_array
from ns_granular.navier_stokes.pde import make_grid
from ns_granular.navier_stokes.steady_2d import Steady2DConfig, solve_steady_2d

ALPHA = 0.95
RATIOS = (1.6, 1.65, 1.75, 2.0)
GRID = 15
EPSILON = 1e-3
SEEDS = (0, 1)
#: Scaled time of each run (3000 collisions per particle, as the DSMC's), and the
#: snapshots' interval (5 collisions per particle, as the DSMC's samples).
S_MAX = 1500.0
SNAPSHOT_S = 2.5
#: The growth fit's window: from this times the least modulation before it grows to
#: this fraction of the late value (:func:`growth_rate`).
GROWTH_WINDOW = (3.0, 0.3)
LATE_TAU = 300.0
OUT = Path("docs/data/shear_beyond_2d.json")
DSMC = Path("docs/data/shear_boundary_dsmc")
#: No figure: ``table`` prints the comparison.
FIGURE_FILES: tuple[str, ...] = ()
JS = (-1, 0, 1)


def collision_factor(fields: np.ndarray) -> np.ndarray:
    """:math:`d\\tau/ds` over its HCS value, :math:`\\langle\\tilde n^2\\sqrt{\\tilde T}\\rangle
    / \\langle\\tilde n\\rangle`, of fields (..., 4, N, N): one value per leading index."""
    n, T = fields[..., 0, :, :], fields[..., 3, :, :]
    return np.mean(n**2 * np.sqrt(T), axis=(-2, -1)) / np.mean(n, axis=(-2, -1))


def growth_rate(tau: np.ndarray, modulation: np.ndarray) -> float | None:
    """The slope of ln(modulation) against tau inside :data:`GROWTH_WINDOW`: after its
    least value before it first exceeds the upper end (a noisy start's other modes
    decay first), from the lower end's factor times that least value (None where
    fewer than 4 samples lie there)."""
    late = float(np.median(modulation[tau >= tau[-1] - LATE_TAU]))
    first_hi = int(np.argmax(modulation > GROWTH_WINDOW[1] * late))
    low = int(np.argmin(modulation[:first_hi])) if first_hi > 0 else 0
    keep = low + np.flatnonzero(modulation[low:first_hi] > GROWTH_WINDOW[0] * modulation[low])
    if keep.size < 4:
        return None
    return float(np.polyfit(tau[keep], np.log(modulation[keep]), 1)[0])


def oscillation(tau: np.ndarray, d1: np.ndarray) -> dict[str, float]:
    r"""The period of d_1 over the run's second half and how much of it travels.

    :math:`d_1(\tau) = A_+e^{-i\omega\tau} + A_-e^{i\omega\tau}`: the two waves
    travelling along the bands, one each way.  Their powers are the complex spectrum's
    at :math:`\mp\omega`, the peak of the power summed over both signs (refined by a
    parabola through the three largest bins); the travelling share is
    :math:`|P_+ - P_-|/(P_+ + P_-)`, one for a travelling wave, zero for a standing one.
    """
    half = tau >= tau[-1] / 2
    z = d1[half] - d1[half].mean()
    power = np.abs(np.fft.fft(z)) ** 2
    # the mean spacing: Navier-Stokes' tau steps follow the state's collision factor
    spacing = float(tau[half][-1] - tau[half][0]) / (z.size - 1)
    freq = np.fft.fftfreq(z.size, d=spacing)
    positive = np.arange(1, (z.size - 1) // 2 + 1)
    both = power[positive] + power[-positive]
    i = int(np.argmax(both[1:-1])) + 1
    a, b, c = np.log(both[i - 1 : i + 2])
    peak = freq[positive[i]] + 0.5 * (a - c) / (a - 2 * b + c) * (freq[1] - freq[0])
    plus, minus = power[-positive[i]], power[positive[i]]  # e^{-i w tau}, e^{+i w tau}
    return {"period_tau": float(1 / peak), "travelling": float(abs(plus - minus) / (plus + minus))}


def summarise(
    tau: np.ndarray, modes: dict[int, np.ndarray], modulation: np.ndarray
) -> dict[str, Any]:
    """Growth, late density modulation, period and travelling share of one run."""
    density = np.sqrt(sum(np.abs(modes[j]) ** 2 for j in JS))
    late = tau >= tau[-1] - LATE_TAU
    return {
        "growth_per_tau": growth_rate(tau, modulation),
        "late_density_modulation": float(np.median(density[late])),
        **oscillation(tau, modes[1]),
    }


def navier_stokes(
    ratio: float, grid: int = GRID, s_max: float = S_MAX, start: str = "noise", seed: int = 0
) -> dict[str, Any]:
    """The linear mode and a 2D run from the 1D state plus noise (module docstring), or
    plus :data:`EPSILON` of the leading mode (``start`` ``mode``: one travelling wave)."""
    scene = Scene(ALPHA, 2, L_over_Lc=ratio)
    res = solve_steady_2d(Steady2DConfig(scene, grid=grid, error_estimate=False))
    if res.fields is None or res.leading_mode is None:
        raise RuntimeError(f"no shear state at L/L_c {ratio}: {res.message}")
    factor = float(collision_factor(res.fields))
    per_tau = 1 / ((2 + 2) / 2 * factor)
    lam, omega = res.values["leading_eigenvalue"], res.extra["leading_frequency"]
    perturbed = fields_from_array(
        make_grid(scene.l_M, grid, 2),
        res.fields
        + EPSILON
        * (
            res.leading_mode
            if start == "mode"
            else np.random.default_rng(seed).standard_normal(res.fields.shape)
        ),
    )
    run = EvolveConfig(
        scene.with_initial(GivenState(state=perturbed)),
        geometry="2d",
        grid=grid,
        s_max=s_max,
        snapshot_interval=SNAPSHOT_S,
        steady_tol=1e-30,
        # fourth order: forward Euler adds about omega^2 ds / 2 to an oscillatory
        # mode's growth rate, a quarter of it here at the default step
        solver="rk4",
        wall_budget_s=1800.0,
    )
    ds = evolve(run).dataset
    snaps, s = ds["snapshots"].values, ds["snapshot_s"].values
    centres = (np.arange(grid) + 0.5) * scene.l_M / grid
    x, y = np.meshgrid(centres, centres, indexing="ij")
    n = snaps[:, 0]
    mass = np.sum(n, axis=(1, 2))
    # the DSMC's band modulation: its flow modes over sqrt(<v^2>), v^2 = u^2 + d T
    scale = np.sqrt(
        np.sum(n * (snaps[:, 1] ** 2 + snaps[:, 2] ** 2 + 2 * snaps[:, 3]), axis=(1, 2)) / mass
    )
    modes, squares = {}, np.zeros(s.size)
    for j in JS:
        wave = np.exp(1j * scene.k_m * (j * x + y))
        modes[j] = np.sum(n * wave, axis=(1, 2)) / mass
        squares += np.abs(modes[j]) ** 2
        for c in (1, 2):
            flow = np.sum(n * snaps[:, c] * wave, axis=(1, 2)) / mass
            squares += (2 * np.abs(flow) / scale) ** 2
    # tau by the collision factor of each snapshot, integrated over s
    factors = collision_factor(snaps)
    tau = np.concatenate([[0.0], np.cumsum(2 * 0.5 * (factors[1:] + factors[:-1]) * np.diff(s))])
    tau += 2 * factors[0] * s[0]
    out = {
        "ratio": ratio,
        "seed": seed,
        "linear_rate_per_s": lam,
        "linear_frequency_per_s": omega,
        "collision_factor": factor,
        "late_collision_factor": float(np.median(factors[tau >= tau[-1] - LATE_TAU])),
        "linear_rate_per_tau": lam * per_tau,
        "linear_period_tau": 2 * math.pi / (omega * per_tau),
        "symmetry": res.values["leading_symmetry"],
        **summarise(tau, modes, np.sqrt(squares)),
        "s_final": float(s[-1]),
    }
    logging.info("L/L_c %g: %s", ratio, {k: v for k, v in out.items() if isinstance(v, float)})
    return out


def dsmc_rows(root: Path) -> list[dict[str, Any]]:
    """The same summaries of the DSMC seeds (the growth from every seed, the period and
    the density modulation from those that recorded the density modes)."""
    rows = []
    for path in sorted(root.glob("R*_seed_*.json")):
        r = json.loads(path.read_text())
        tau, mod = np.array(r["tau"]), np.array(r["modulation"])
        row: dict[str, Any] = {
            "ratio": r["ratio"],
            "seed": r["seed"],
            "growth_per_tau": growth_rate(tau, mod),
            "late_modulation_over_noise": r["late_modulation"] / r["noise_floor"],
        }
        if "density_modes" in r:
            modes = {
                int(j): np.array(m["re"]) + 1j * np.array(m["im"])
                for j, m in r["density_modes"].items()
            }
            row.update(summarise(tau, modes, mod))
        rows.append(row)
    return rows


def compute(
    out: Path,
    ratios: tuple[float, ...],
    grid: int = GRID,
    s_max: float = S_MAX,
    start: str = "noise",
) -> dict[str, Any]:
    payload = {
        "alpha": ALPHA,
        "grid": grid,
        "epsilon": EPSILON,
        "seeds": list(SEEDS) if start == "noise" else [],
        "start": start,
        "s_max": s_max,
        "rows": [
            navier_stokes(r, grid, s_max, start, seed)
            for r in ratios
            for seed in (SEEDS if start == "noise" else (0,))
        ],
        **provenance("studies/shear_beyond_2d.py compute"),
    }
    write_json(out, payload)
    return payload


def table(data: Path, dsmc: Path) -> list[str]:
    """Per L/L_c: Navier-Stokes' linear and nonlinear figures beside the DSMC seeds'
    medians (their range in brackets)."""
    ns_rows = json.loads(data.read_text())["rows"]
    seeds = dsmc_rows(dsmc)
    head = "L/L_c  source            growth/tau        period (tau)   density modulation  "
    lines = [head + "travelling share"]

    def cell(values: list[float | None], fmt: str) -> str:
        v = [x for x in values if x is not None]
        if not v:
            return "-"
        med = float(np.median(v))
        return f"{med:{fmt}} [{min(v):{fmt}}, {max(v):{fmt}}]" if len(v) > 1 else f"{med:{fmt}}"

    def row(ratio: float, source: str, runs: list[dict[str, Any]]) -> str:
        growth = cell([r["growth_per_tau"] for r in runs], ".3g")
        return (
            f"{ratio:<6g} {source:<17} {growth:<17} "
            f"{cell([r.get('period_tau') for r in runs], '.3g'):<14} "
            f"{cell([r.get('late_density_modulation') for r in runs], '.3g'):<19} "
            f"{cell([r.get('travelling') for r in runs], '.2f')}"
        )

    for ratio in sorted({r["ratio"] for r in ns_rows} | {s["ratio"] for s in seeds}):
        runs = [r for r in ns_rows if r["ratio"] == ratio]
        if runs:
            r = runs[0]
            lines.append(
                f"{ratio:<6g} {'NS linear':<17} {r['linear_rate_per_tau']:<17.4g} "
                f"{r['linear_period_tau']:<14.4g}"
            )
            lines.append(row(ratio, f"NS ({len(runs)} runs)", runs))
        mine = [s for s in seeds if s["ratio"] == ratio]
        if mine:
            lines.append(row(ratio, f"DSMC ({len(mine)} seeds)", mine))
    return lines


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="the linear modes and the 2D runs")
    c.add_argument("--out", type=Path, default=OUT)
    c.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS))
    c.add_argument("--grid", type=int, default=GRID)
    c.add_argument("--s-max", type=float, default=S_MAX, dest="s_max")
    c.add_argument(
        "--start",
        choices=("noise", "mode"),
        default="noise",
        help="the perturbation of the 1D state: noise, or the leading mode (one wave)",
    )
    t = sub.add_parser("table", help="Navier-Stokes beside the DSMC")
    t.add_argument("--data", type=Path, default=OUT)
    t.add_argument("--dsmc", type=Path, default=DSMC)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        compute(args.out, tuple(args.ratios), args.grid, args.s_max, args.start)
    else:
        print("\n".join(table(args.data, args.dsmc)))


if __name__ == "__main__":
    main()
