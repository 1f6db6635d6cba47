"""Where the free shear state stops being stable in 2D (the paper's second open
question, Sec. V): the spectrum of the 2D equations about the 1D shear state, in the
square box and in boxes of other aspect ratio, by block along the bands.

The 1D shear state (Newton, spectral, N points) embedded in a 2D box, constant along
the bands, is a steady state of the 2D spectral discretisation of
``evolve --geometry 2d``.  Since it does not vary along the bands (y), the Jacobian of
the 2D rate is block-diagonal in the wave number q along them: each block is a
4N x 4N complex matrix for perturbations :math:`\\delta(x)e^{iqy}`
(:func:`ns_granular.navier_stokes.steady_2d.band_block`), and a box of sides L (across
the bands) and aL (along them) holds the blocks :math:`q_m = m k_m / a`.  The leading
eigenvalue is the largest real part among the modes that are not neutral (translation
along x, the conserved total).

``compute`` scans L/L_c at each alpha of ``ALPHAS`` (square box) and at each aspect of
``ASPECTS`` (alpha ``ASPECT_ALPHA``), finds the first L/L_c where the leading real
part crosses zero (bisection to ``RATIO_TOL``) on two grids, whose difference is the
grid's error, and names the mode (its m, frequency, and which field carries it).
``map`` tabulates the growth rate of every wave number along the bands,
:math:`\\max\\Re\\lambda(q)`, over (L/L_c, q / k_m) at ``ASPECT_ALPHA``: its zero
contour is the neutral curve, and the lines :math:`q = m k_m / a` read a box's
stability off it.  ``plot`` draws the boundary against alpha with the paper's "about
1.7" and the HCS's clustering threshold, the boundary against the aspect, and the
map.

Commands::

    python studies/shear_stability_2d.py compute      # about 5 minutes
    python studies/shear_stability_2d.py map          # about 2 minutes
    python studies/shear_stability_2d.py plot         # seconds
    python studies/shear_stability_2d.py table        # seconds
    python studies/shear_stability_2d.py export       # the square box's boundary, for solve

Data: ``docs/data/shear_stability_2d.json`` (boundaries), ``docs/data/shear_stability_2d_map.nc``
(the growth map); figure ``docs/figures/fig_shear_stability_2d.png``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from ns_granular.app.plotting import save_figure
from ns_granular.core.io import provenance, read_dataset, write_dataset, write_json
from ns_granular.core.scene import Scene
from ns_granular.navier_stokes.steady_2d import (
    Steady2DConfig,
    band_block,
    shear_profile,
    solve_steady_2d,
)

ALPHAS = (0.6, 0.7, 0.75, 0.8, 0.85, 0.875, 0.9, 0.925, 0.95, 0.97, 0.99)
GRIDS = (15, 21)
#: The scan's box sizes, and the bisection's tolerance on the crossing.
RATIOS = (1.02, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0)
RATIO_TOL = 2e-3
#: Boxes of other aspect (side along the bands over the side across them), at this alpha.
ASPECT_ALPHA = 0.95
ASPECTS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.05, 1.1, 1.15, 1.2, 1.3, 1.5, 2.0)
#: The aspects' scan, finer: their stable windows can be narrow.
ASPECT_RATIOS = tuple(round(float(r), 2) for r in np.arange(1.02, 2.001, 0.04))
#: The growth map's axes: L/L_c, and q / k_m.
MAP_RATIOS = tuple(round(float(r), 2) for r in np.arange(1.02, 2.001, 0.02))
MAP_Q = tuple(round(float(q), 2) for q in np.arange(0.02, 3.001, 0.02))
MAP_GRID = 15
#: The paper's "typically, L/L_c >~ 1.7" (Sec. V).
PAPER_RATIO = 1.7
OUT = Path("docs/data/shear_stability_2d.json")
MAP = Path("docs/data/shear_stability_2d_map.nc")
#: The boundary as ``solve`` reads it (``export``).
PACKAGE_TABLE = Path("src/ns_granular/data/shear_stability_2d.json")
FIGURE = Path("docs/figures/fig_shear_stability_2d.png")
FIGURE_FILES = ("fig_shear_stability_2d.png",)
FIELDS = ("n", "u_x", "u_y", "T")


def spectrum(alpha: float, ratio: float, grid: int, aspect: float = 1.0) -> dict[str, Any]:
    """The leading non-neutral eigenvalue about the 1D shear state, its block m, each
    field's share of the mode's squares, the neutral count and the 2D residual
    (:func:`ns_granular.navier_stokes.steady_2d.solve_steady_2d`)."""
    scene = Scene(alpha, 2, L_over_Lc=ratio)
    cfg = Steady2DConfig(scene, grid=grid, aspect=aspect, error_estimate=False)
    res = solve_steady_2d(cfg)
    if not res.success or res.leading_mode is None:
        return {"ratio": ratio, "message": res.message}
    squares = np.sum(res.leading_mode**2, axis=(1, 2))
    # the x-uniform part of u_x: a shear flow across the bands' own (the other shear mode)
    across = res.leading_mode.shape[1] * np.sum(res.leading_mode[1].mean(axis=0) ** 2)
    return {
        "ratio": ratio,
        "leading_real": res.values["leading_eigenvalue"],
        "leading_imag": res.extra["leading_frequency"],
        "leading_m": res.extra["leading_m"],
        "field_shares": dict(zip(FIELDS, (squares / squares.sum()).tolist(), strict=True)),
        "other_shear_share": float(across / squares.sum()),
        "neutral": res.extra["neutral_modes"],
        "residual_2d": res.extra["residual"],
    }


def _solved(alpha: float, ratio: float, grid: int, aspect: float) -> dict[str, Any]:
    """:func:`spectrum` at ``ratio``; a RuntimeError where there is no shear state."""
    s = spectrum(alpha, ratio, grid, aspect)
    if "leading_real" not in s:
        raise RuntimeError(f"no shear state at L/L_c {ratio} (alpha {alpha}): {s['message']}")
    return s


def crossing(
    alpha: float,
    grid: int,
    lo: float,
    hi: float,
    lo_unstable: bool,
    aspect: float = 1.0,
    tol: float = RATIO_TOL,
) -> float:
    """Bisection of the leading real part's zero between ``lo`` (unstable or not, as
    ``lo_unstable`` says) and ``hi``, on the other side of it."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if (_solved(alpha, mid, grid, aspect)["leading_real"] > 0) == lo_unstable:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _mode(at: dict[str, Any]) -> dict[str, Any]:
    return {
        "m": at["leading_m"],
        "frequency": at["leading_imag"],
        "shares": at["field_shares"],
        "other_shear_share": at["other_shear_share"],
    }


def boundary_row(
    alpha: float, grid: int, ratios: tuple[float, ...], aspect: float, tol: float
) -> dict[str, Any]:
    """The scan, every change of stability along it (bisected, with the unstable side's
    mode) and the boundary: the first change from stable to unstable, ``None`` where the
    scan's first box is already unstable (``unstable_from_first``) or none is."""
    t0 = time.perf_counter()
    scan = [spectrum(alpha, r, grid, aspect) for r in ratios]
    done = [s for s in scan if "leading_real" in s]
    unstable = [s["leading_real"] > 0 for s in done]
    changes = []
    for i in range(1, len(done)):
        if unstable[i] != unstable[i - 1]:
            to = "unstable" if unstable[i] else "stable"
            try:
                lo, hi = done[i - 1]["ratio"], done[i]["ratio"]
                at = crossing(alpha, grid, lo, hi, unstable[i - 1], aspect, tol)
                side = _solved(alpha, at + tol if unstable[i] else at - tol, grid, aspect)
            except RuntimeError as err:  # no 1D state inside the bracket: stop there
                changes.append({"ratio": None, "to": to, "message": str(err)})
                break
            changes.append({"ratio": at, "to": to, "mode": _mode(side)})
    first = bool(done) and unstable[0]
    boundary = None if first or not changes else changes[0]["ratio"]
    mode = _mode(done[0]) if first else (changes[0].get("mode", {}) if changes else {})
    logging.info(
        "alpha %g, aspect %g, %d points: boundary %s, changes at %s (%.0f s)",
        alpha,
        aspect,
        grid,
        boundary,
        [c["ratio"] for c in changes],
        time.perf_counter() - t0,
    )
    return {
        "alpha": alpha,
        "aspect": aspect,
        "grid": grid,
        "scan": scan,
        "boundary": boundary,
        "unstable_from_first": first,
        "changes": changes,
        "mode": mode,
        "clustering_ratio": Scene(alpha, 2, L_over_Lc=1.1).clustering_ratio,
    }


def compute(
    out: Path,
    alphas: tuple[float, ...],
    grids: tuple[int, ...],
    ratios: tuple[float, ...],
    aspects: tuple[float, ...],
    aspect_ratios: tuple[float, ...] = ASPECT_RATIOS,
    tol: float = RATIO_TOL,
) -> dict[str, Any]:
    rows = [boundary_row(a, g, ratios, 1.0, tol) for a in alphas for g in grids]
    long = [boundary_row(ASPECT_ALPHA, g, aspect_ratios, a, tol) for a in aspects for g in grids]
    payload = {
        "rows": rows,
        "aspect_rows": long,
        "ratio_tolerance": tol,
        **provenance("studies/shear_stability_2d.py compute"),
    }
    write_json(out, payload)
    return payload


def growth_map(
    out: Path, alpha: float, ratios: tuple[float, ...], qs: tuple[float, ...], grid: int
) -> xr.Dataset:
    """The largest real part of each block :math:`q = (q/k_m) k_m` over L/L_c (NaN where
    the 1D state is not found), and the m = 0 block's leading non-neutral one."""
    growth = np.full((len(ratios), len(qs)), np.nan)
    zero = np.full(len(ratios), np.nan)
    for i, ratio in enumerate(ratios):
        scene = Scene(alpha, 2, L_over_Lc=ratio)
        profile = shear_profile(scene, grid)
        if isinstance(profile, str):
            logging.warning("L/L_c %g: %s", ratio, profile)
            continue
        for j, q in enumerate(qs):
            growth[i, j] = np.max(np.linalg.eigvals(band_block(scene, profile, q * scene.k_m)).real)
        values = np.linalg.eigvals(band_block(scene, profile, 0.0))
        zero[i] = np.max(values.real[np.abs(values) >= 1e-4])
    ds = xr.Dataset(
        {
            "growth": (
                ("L_over_Lc", "q_over_k"),
                growth,
                {"units": "1/s", "long_name": "max Re lambda(q)"},
            ),
            "growth_m0": (
                "L_over_Lc",
                zero,
                {"units": "1/s", "long_name": "leading non-neutral, q = 0"},
            ),
        },
        coords={"L_over_Lc": list(ratios), "q_over_k": list(qs)},
        attrs={"alpha": alpha, "grid": grid, **provenance("studies/shear_stability_2d.py map")},
    )
    write_dataset(ds, out)
    return ds


def export(data: Path, out: Path) -> dict[str, Any]:
    """The finest grid's square-box boundary by alpha, with the grids' difference, for
    :func:`ns_granular.core.accuracy.stability_ratio`."""
    rows = json.loads(data.read_text())["rows"]
    alphas = sorted({r["alpha"] for r in rows})
    table_rows = []
    for a in alphas:
        by_grid = sorted((r for r in rows if r["alpha"] == a), key=lambda r: r["grid"])
        table_rows.append(
            {
                "alpha": a,
                "boundary": by_grid[-1]["boundary"],
                "grid_difference": abs(by_grid[-1]["boundary"] - by_grid[0]["boundary"]),
                "mode": {k: by_grid[-1]["mode"][k] for k in ("m", "frequency")},
            }
        )
    payload = {
        "description": "L/L_c at which the 1D free shear state of hard disks (granular "
        "coefficients, square box) becomes unstable in 2D, by alpha; bisection "
        f"resolution {RATIO_TOL}",
        "dim": 2,
        "coefficients": "granular",
        "ratio_tolerance": RATIO_TOL,
        "rows": table_rows,
        **provenance("studies/shear_stability_2d.py export"),
    }
    write_json(out, payload)
    return payload


def _mode_words(mode: dict[str, Any]) -> str:
    """The mode's m, kind, and its two largest field shares and the other shear's."""
    if not mode:
        return "-"
    kind = f"oscillatory {mode['frequency']:.3f}/s" if mode["frequency"] > 1e-4 else "real"
    top = sorted(mode["shares"].items(), key=lambda kv: -kv[1])[:2]
    shares = ", ".join(f"{k} {v:.2f}" for k, v in top)
    return f"m {mode['m']}, {kind}; {shares}; other shear {mode['other_shear_share']:.2f}"


def stable_windows(row: dict[str, Any]) -> list[tuple[float, float | None]]:
    """The row's stable ranges of L/L_c, from its scan's first box (``None``: stable to
    its last), up to a change whose bisection found no state."""
    edges = [c["ratio"] for c in row["changes"]]
    start = None if row["unstable_from_first"] else row["scan"][0]["ratio"]
    windows: list[tuple[float, float | None]] = []
    for change, edge in zip(row["changes"], edges, strict=True):
        if edge is None:  # the bisection found no state: the window's end is unknown
            return windows
        if change["to"] == "stable":
            start = edge
        elif start is not None:
            windows.append((start, edge))
            start = None
    if start is not None:
        windows.append((start, None))
    return windows


def table(data: Path) -> list[str]:
    payload = json.loads(data.read_text())
    head = "alpha  aspect  points  stable L/L_c    mode at the stable end"
    lines = [f"{head:<96}HCS clustering L/L_c"]
    for r in payload["rows"] + payload["aspect_rows"]:
        last = r["scan"][-1]["ratio"]
        windows = stable_windows(r)
        text = ", ".join(f"{a:.3f}-{f'>{last}' if b is None else f'{b:.3f}'}" for a, b in windows)
        ends = [c for c in r["changes"] if c["to"] == "unstable"]
        mode = _mode_words(ends[0].get("mode", {}) if ends else r["mode"])
        lines.append(
            f"{r['alpha']:<6g} {r['aspect']:>6g}  {r['grid']:>6}  {text or f'none to {last}':<15} "
            f"{mode:<64}{r['clustering_ratio']:>8.3f}"
        )
    return lines


def plot(data: Path, growth: Path, png: Path) -> None:
    payload = json.loads(data.read_text())
    fig, (ax_a, ax_r, ax_m) = plt.subplots(1, 3, figsize=(16.5, 4.5))
    for grid, marker in zip(GRIDS, ("o", "x"), strict=False):
        rows = [r for r in payload["rows"] if r["grid"] == grid and r["boundary"] is not None]
        ax_a.plot(
            [r["alpha"] for r in rows],
            [r["boundary"] for r in rows],
            marker,
            label=f"2D boundary, {grid} points",
        )
    rows = sorted((r for r in payload["rows"] if r["grid"] == GRIDS[-1]), key=lambda r: r["alpha"])
    ax_a.plot(
        [r["alpha"] for r in rows],
        [r["clustering_ratio"] for r in rows],
        "k:",
        label="HCS clustering threshold",
    )
    ax_a.axhline(PAPER_RATIO, color="grey", ls="--", label='the paper\'s "about 1.7"')
    ax_a.set(xlabel="alpha", ylabel="L / L_c", title="square box: first unstable L/L_c")
    ax_a.legend(fontsize=8)
    for k, grid in enumerate(GRIDS):
        rows = [r for r in payload["aspect_rows"] if r["grid"] == grid]
        shift = 0.012 * (k - 0.5)
        for r in rows:
            last = r["scan"][-1]["ratio"]
            for lo, hi in stable_windows(r):
                ax_r.plot([r["aspect"] + shift] * 2, [lo, last if hi is None else hi], f"C{k}-")
                if hi is None:
                    ax_r.plot(r["aspect"] + shift, last, f"C{k}^")
            if not stable_windows(r):
                ax_r.plot(r["aspect"] + shift, 1.0, f"C{k}x")
        ax_r.plot([], [], f"C{k}-", label=f"stable, {grid} points")
    ax_r.set(
        xlabel="aspect a (side along the bands / across)",
        ylabel="L / L_c",
        title=f"alpha {ASPECT_ALPHA}: stable ranges (^: beyond, x: none)",
    )
    ax_r.legend(fontsize=8)
    ds = read_dataset(growth)
    mesh = ax_m.pcolormesh(
        ds["L_over_Lc"],
        ds["q_over_k"],
        ds["growth"].T,
        cmap="RdBu_r",
        vmin=-0.08,
        vmax=0.08,
        shading="nearest",
    )
    ax_m.contour(ds["L_over_Lc"], ds["q_over_k"], ds["growth"].T, levels=[0.0], colors="k")
    for m in (1, 2):
        ax_m.axhline(m, color="grey", lw=0.8, ls="--")
    fig.colorbar(mesh, ax=ax_m, label="max Re lambda (per s)")
    ax_m.set(
        xlabel="L / L_c",
        ylabel="q / k_m",
        title=f"alpha {ds.attrs['alpha']}: max Re lambda(q), zero contour",
    )
    save_figure(fig, png)
    logging.info("wrote %s", png)


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="the boundaries, by alpha and by aspect")
    c.add_argument("--out", type=Path, default=OUT)
    c.add_argument("--alphas", type=float, nargs="+", default=list(ALPHAS))
    c.add_argument("--grids", type=int, nargs="+", default=list(GRIDS))
    c.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS))
    c.add_argument("--aspects", type=float, nargs="+", default=list(ASPECTS))
    c.add_argument(
        "--aspect-ratios",
        type=float,
        nargs="+",
        default=list(ASPECT_RATIOS),
        dest="aspect_ratios",
        help="the aspects' scan of L/L_c",
    )
    c.add_argument("--ratio-tol", type=float, default=RATIO_TOL, dest="tol")
    m = sub.add_parser("map", help="the growth rate over L/L_c and the wave number along the bands")
    m.add_argument("--out", type=Path, default=MAP)
    m.add_argument("--ratios", type=float, nargs="+", default=list(MAP_RATIOS))
    m.add_argument("--qs", type=float, nargs="+", default=list(MAP_Q), help="q / k_m")
    m.add_argument("--grid", type=int, default=MAP_GRID)
    f = sub.add_parser("plot", help="the figure")
    f.add_argument("--data", type=Path, default=OUT)
    f.add_argument("--map", type=Path, default=MAP, dest="growth")
    f.add_argument("--png", type=Path, default=FIGURE)
    t = sub.add_parser("table", help="the boundaries by alpha, aspect and grid")
    t.add_argument("--data", type=Path, default=OUT)
    e = sub.add_parser("export", help="the finest grid's boundary, for solve's refusals")
    e.add_argument("--data", type=Path, default=OUT)
    e.add_argument("--out", type=Path, default=PACKAGE_TABLE)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        compute(
            args.out,
            tuple(args.alphas),
            tuple(args.grids),
            tuple(args.ratios),
            tuple(args.aspects),
            tuple(args.aspect_ratios),
            tol=args.tol,
        )
    elif args.cmd == "map":
        growth_map(args.out, ASPECT_ALPHA, tuple(args.ratios), tuple(args.qs), args.grid)
    elif args.cmd == "plot":
        plot(args.data, args.growth, args.png)
    elif args.cmd == "export":
        export(args.data, args.out)
    else:
        print("\n".join(table(args.data)))


if __name__ == "__main__":
    main()
