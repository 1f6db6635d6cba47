"""Figures: steady profiles against the theory, and the scaled velocity field (Fig. 1).

Figures are built with :class:`matplotlib.figure.Figure` (no pyplot state, no GUI
backend) and written atomically.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ns_granular.core.io import atomic_write_bytes
from ns_granular.core.theory import FreeShearTheory

__all__ = [
    "BRANCH_KEYS",
    "DESCRIPTIONS",
    "LABELS",
    "STYLES",
    "add_legends",
    "alpha_colour",
    "draw_dsmc_points",
    "plot_branches",
    "plot_profiles",
    "plot_velocity_fields",
    "save_figure",
    "stack_branches",
    "style",
]

#: One line style per description in every figure of the project: the colour says which
#: restitution coefficient, the style which description.
STYLES: dict[str, dict[str, Any]] = {
    "navier_stokes": {"ls": "-", "lw": 1.4},
    "paper": {"ls": ":", "lw": 1.4},
    "wnl": {"ls": "--", "lw": 1.0},
    "shakhov": {"ls": "-.", "lw": 1.2},
    "bgk": {"ls": (0, (3, 1, 1, 1, 1, 1)), "lw": 1.0},
    "boltzmann": {"ls": "-", "lw": 2.4, "alpha": 0.45},
    "maxwell": {"ls": (0, (6, 2)), "lw": 1.2},
    "burnett": {"ls": (0, (8, 2, 2, 2)), "lw": 1.0},
    "maxwell_pressure_only": {"ls": (0, (1, 2)), "lw": 1.0},
    "dsmc": {"ls": "none", "marker": "o", "ms": 4},
}
#: The descriptions' names in legends.
DESCRIPTIONS = {
    "navier_stokes": "Navier-Stokes",
    "paper": "paper's theory (eqs. 3.20-3.26)",
    "wnl": "weakly nonlinear theory",
    "shakhov": "Shakhov kinetic model",
    "bgk": "BGK kinetic model",
    "boltzmann": "Boltzmann equation (deterministic)",
    "maxwell": "Navier-Stokes + Maxwell closure",
    "burnett": "Navier-Stokes + Burnett closure",
    "maxwell_pressure_only": "Maxwell closure, pressure only",
    "dsmc": "DSMC",
}
#: Axis labels of the observables, as mathematics.
LABELS = {
    "A_n": r"$A_n$",
    "A_T": r"$A_T$",
    "omega_tilde": r"$\tilde\omega$",
    "cooling_ratio": r"$\zeta^*_S/\zeta^*$",
    "energy_ratio": r"$E/(d\theta/2)$",
    "a_xx": r"$a_{xx}$",
    "L_over_Lc": r"$L/L_c$",
}


def style(description: str, alpha: float | None = None) -> dict[str, Any]:
    """Matplotlib keywords of ``description`` (:data:`STYLES`), coloured by ``alpha``."""
    out = dict(STYLES[description])
    if alpha is not None:
        out["color"] = alpha_colour(alpha)
    return out


def add_legends(ax: Any, alphas: Any, descriptions: Any, *, loc: str = "best") -> None:
    """Two legends: the colour of each alpha, and the style of each description."""
    from matplotlib.lines import Line2D

    colours = [
        Line2D([], [], color=alpha_colour(a), lw=2, label=rf"$\alpha = {float(a):g}$")
        for a in alphas
    ]
    first = ax.legend(handles=colours, fontsize=7, loc=loc)
    ax.add_artist(first)
    lines = [Line2D([], [], color="0.2", label=DESCRIPTIONS[d], **STYLES[d]) for d in descriptions]
    ax.legend(handles=lines, fontsize=7, loc="lower right" if loc != "lower right" else "best")


#: One colour per restitution coefficient in every figure of the project.
ALPHA_COLOURS = {0.99: "C4", 0.97: "C2", 0.95: "C1", 0.9: "C0", 0.8: "C3", 0.7: "C5"}
#: Colours of the other alphas, in order of first use.
OTHER_COLOURS = ("C6", "C7", "C8", "C9")


def alpha_colour(alpha: float) -> str:
    """The colour of restitution coefficient ``alpha``: the same in every figure."""
    a = round(float(alpha), 4)
    if a in ALPHA_COLOURS:
        return ALPHA_COLOURS[a]
    return OTHER_COLOURS[round(a * 1e4) % len(OTHER_COLOURS)]


def draw_dsmc_points(ax: Any, points: Any, key: str, alpha: float, **options: Any) -> None:
    """The DSMC's points of a merged sweep at one alpha against L/L_c (``points``: the
    sweep at that alpha).  A corrected sweep (``dsmc_<key>_corrected``, from
    ``studies/fig4_7_dsmc.py correct``) is drawn with its error bounds, filled where
    corrected to the Boltzmann limit and open where only bounded; a raw one as
    ``dsmc_<key>_mean`` +- ``dsmc_<key>_sem``."""
    colour = alpha_colour(alpha)
    if f"dsmc_{key}_corrected" not in points:
        ax.errorbar(
            points["L_over_Lc"],
            points[f"dsmc_{key}_mean"],
            yerr=points[f"dsmc_{key}_sem"],
            fmt="o",
            color=colour,
            label=f"DSMC, alpha {alpha:g}",
            **options,
        )
        return
    to_limit = np.asarray(points[f"dsmc_{key}_to_limit"]) == 1
    for mask, face, what in ((to_limit, colour, "Boltzmann limit"), (~to_limit, "none", "bound")):
        if mask.any():
            ax.errorbar(
                np.asarray(points["L_over_Lc"])[mask],
                np.asarray(points[f"dsmc_{key}_corrected"])[mask],
                yerr=np.asarray(points[f"dsmc_{key}_corrected_error"])[mask],
                fmt="o",
                color=colour,
                mfc=face,
                label=f"DSMC ({what}), alpha {alpha:g}",
                **options,
            )


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 120) -> Path:
    """Render ``fig`` to PNG in memory and write it atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def plot_profiles(
    x: np.ndarray,
    fields: dict[str, np.ndarray],
    l_M: float,
    theory: FreeShearTheory | None,
    *,
    phase: float = 0.0,
    title: str = "",
    others: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] | None = None,
) -> Figure:
    """Profiles n~, T~, u~_y along the gradient (scaled units) with the theory's curves.

    ``phase`` shifts the theory so that its velocity node sits where the data's does;
    ``others`` adds profiles by label (a DSMC's: positions and fields ``n``, ``T``,
    ``uy`` at the same phase, with a band of two standard errors where the fields give
    ``<name>_stderr``).
    """
    fig = Figure(figsize=(7.5, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    labels = {"n": r"$n/n_H$", "T": r"$T/\theta$", "uy": r"$u_y/\sqrt{\theta/m}$"}
    xt = np.linspace(0, l_M, 400)
    prof = theory.profiles(xt - phase) if theory is not None else None
    for ax, key in zip(axes, ("n", "T", "uy"), strict=True):
        ax.plot(x, fields[key], color="k", marker=".", label=DESCRIPTIONS["navier_stokes"],
                **STYLES["navier_stokes"])  # fmt: skip
        for label, (xo, fo) in (others or {}).items():
            ax.plot(xo, fo[key], color="C3", label=label, **{**STYLES["dsmc"], "ms": 2.5})
            if f"{key}_stderr" in fo:  # two standard errors, slab by slab
                band = 2 * fo[f"{key}_stderr"]
                ax.fill_between(xo, fo[key] - band, fo[key] + band, color="C3", alpha=0.25, lw=0)
        if prof is not None:
            ax.plot(xt, prof[key], color="k", label=DESCRIPTIONS["paper"], **STYLES["paper"])
        ax.set_ylabel(labels[key])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("scaled position $l$ (eq. 3.1)")
    if title:
        fig.suptitle(title)
    return fig


def plot_velocity_fields(
    snapshots: list[tuple[float, np.ndarray, np.ndarray]],
    l_M: float,
    *,
    title: str = "",
    stride: int = 1,
) -> Figure:
    """Quiver plots of the scaled velocity u / sqrt(2 theta) at several times (Fig. 1).

    Parameters
    ----------
    snapshots
        ``(label_time, ux, uy)`` triples; velocities in units of sqrt(theta/m).
    l_M
        Box side in scaled units.
    stride
        Plot every ``stride``-th arrow along each axis.
    """
    k = len(snapshots)
    cols = min(2, k)
    rows = math.ceil(k / cols)
    fig = Figure(figsize=(4.2 * cols, 4.4 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax, (t, ux, uy) in zip(axes, snapshots, strict=False):
        nx, ny = ux.shape
        x = (np.arange(nx) + 0.5) * l_M / nx
        y = (np.arange(ny) + 0.5) * l_M / ny
        X, Y = np.meshgrid(x, y, indexing="ij")
        sl = (slice(None, None, stride), slice(None, None, stride))
        scale: Any = None
        ax.quiver(X[sl], Y[sl], ux[sl] / math.sqrt(2), uy[sl] / math.sqrt(2), scale=scale)
        ax.set_title(rf"$\tau \approx {t:.0f}$")
        ax.set_xlabel("$x$ (scaled length $l$)")
        ax.set_ylabel("$y$ (scaled length $l$)")
        ax.set_aspect("equal")
        ax.set_xlim(0, l_M)
        ax.set_ylim(0, l_M)
    for ax in axes[k:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


#: The variables of a branch that :func:`plot_branches` draws.
BRANCH_KEYS = ("A_n", "A_T", "omega_tilde", "cooling_ratio", "L_over_Lc", "stable")


def stack_branches(branches: dict[float, xr.Dataset]) -> xr.Dataset:
    """Branch datasets (:class:`~ns_granular.navier_stokes.continuation.BranchResult`'s)
    by alpha as one over ``(alpha, point)``, with the leading eigenvalue ``lead_eig``."""
    parts = []
    for a, ds in branches.items():
        part = ds[list(BRANCH_KEYS)].assign(lead_eig=ds["eig_real"].isel(mode=0))
        parts.append(
            part.expand_dims(alpha=[a]).assign_coords(point=np.arange(part.sizes["point"]))
        )
    return xr.concat(parts, dim="alpha", join="outer")


def plot_branches(ds: xr.Dataset) -> Figure:
    """Figs. 4, 6 and 7 of full Navier-Stokes: branches over ``(alpha, point)``
    (:func:`stack_branches`) against the paper's and the weakly nonlinear theory, and
    the leading eigenvalue along each branch."""
    from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    keys = ("A_n", "omega_tilde", "cooling_ratio")
    figures = {"A_n": "Fig. 4", "omega_tilde": "Fig. 6", "cooling_ratio": "Fig. 7"}
    for a in ds["alpha"].values:
        b = ds.sel(alpha=a).dropna("point", subset=["L_over_Lc"])
        R = b["L_over_Lc"].values
        Rt = np.linspace(1.0005, float(R.max()), 200)
        paper = [free_shear_state(float(a), 2, L_over_Lc=r) for r in Rt]
        wnl = [weakly_nonlinear_shear_state(float(a), 2, L_over_Lc=r) for r in Rt]
        for ax, key in zip(axes[:3], keys, strict=False):
            ax.plot(R, b[key].values, **style("navier_stokes", a))
            name = "A" if key == "A_n" else key
            for states, description in ((paper, "paper"), (wnl, "wnl")):
                ax.plot(Rt, [getattr(st, name) for st in states], **style(description, a))
            ax.set_ylabel(LABELS[key])
            ax.set_title(f"{LABELS[key]} ({figures[key]})")
        axes[3].plot(R, b["lead_eig"].values, marker=".", **style("navier_stokes", a))
    axes[3].axhline(0, color="k", lw=0.5)
    axes[3].set_ylabel("leading eigenvalue (per unit $s$)")
    axes[3].set_title("stability of the 1D branch ($u_x$ included)")
    add_legends(axes[0], ds["alpha"].values, ("navier_stokes", "paper", "wnl"), loc="upper left")
    for ax in axes:
        ax.set_xlabel(LABELS["L_over_Lc"])
        ax.grid(alpha=0.3)
    return fig
