"""DSMC collision-partner schemes: viscosity against cell size and time step, and the HCS.

For each scheme of ``dsmc.core.COLLISION_SCHEMES`` (``cell``: uniformly random
partner in the cell; ``nearest``: nearest neighbour, no immediate repeat), the
effective shear viscosity from the decay of a seeded shear wave (alpha = 0.95, disks,
L = 0.8 L_c, 30 particles per cell, :mod:`dsmc.viscosity`) against the cell size and
the time step, with the mean collision separation (MCS) and the cost in particle-steps
per unit of physical time; and the homogeneous cooling state of hard spheres
(d ln T / d tau and a2 at alpha = 0.9 and 0.8) against event-driven MD (DynamO,
packing fraction 0.005, 12 runs: :data:`dsmc.run.MD_HCS`).

Each finished row is appended to the output file atomically, so an interrupted run
resumes where it stopped (rows already present are skipped).

Expected runtime: about 15 minutes (2 cores).

Commands::

    python studies/dsmc_collision_schemes.py compute --out docs/data/collision_schemes.nc
    python studies/dsmc_collision_schemes.py report docs/data/collision_schemes.nc
    python studies/dsmc_collision_schemes.py compute --quick --out out/cs.nc   # smoke
"""

from __future__ import annotations

import argparse
import itertools
import logging
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from dsmc.core import COLLISION_SCHEMES, DSMCConfig
from dsmc.run import MD_HCS, run_hcs
from dsmc.viscosity import measure_viscosity
from ns_granular.core.io import append_dataset, read_dataset
from ns_granular.core.scene import Scene

ALPHA = 0.95
PPC = 30
#: HCS runs: hard spheres, cells of one mean free path, 30 per cell, tau to 300.
HCS_BOX, HCS_CELL, HCS_TAU = 10.0, 1.0, 300.0


def _append(path: Path, row: dict[str, float | str]) -> None:
    """Add one row to the table at ``path`` (atomic rewrite)."""
    new = xr.Dataset(
        {
            k: ("run", np.array([v], dtype=object if isinstance(v, str) else float))
            for k, v in row.items()
        }
    )
    attrs = {"alpha": ALPHA, "particles_per_cell": PPC, "study": "dsmc_collision_schemes"}
    append_dataset(new, path, "run", attrs)


def _key(kind: str, scheme: str, alpha: float, cell: float, dt: float) -> tuple:
    return (kind, scheme, round(alpha, 6), round(cell, 6), round(dt, 6))


def _done(path: Path) -> set[tuple]:
    if not path.exists():
        return set()
    ds = read_dataset(path)
    cols = [ds[k].values for k in ("kind", "scheme", "alpha", "cell", "dt")]
    return {
        _key(str(k), str(s), float(a), float(c), float(d))
        for k, s, a, c, d in zip(*cols, strict=True)
    }


def compute(
    schemes: list[str],
    cells: list[float],
    dts: list[float],
    hcs_dts: list[float],
    seeds: int,
    tau: float,
    out: str,
) -> None:
    path = Path(out)
    done = _done(path)
    for scheme, cell, dt in itertools.product(schemes, cells, dts):
        if _key("viscosity", scheme, ALPHA, cell, dt) in done:
            continue
        scene = Scene.hcs_box(ALPHA, 2, cell)
        m = round(scene.L / cell)
        cfg = DSMCConfig(scene, PPC * m * m, cell_size=cell, dt=dt, seed=11, collisions=scheme)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the settings are the point of the study
            r = measure_viscosity(cfg, seeds=seeds, tau_end=tau)
        row = {
            "kind": "viscosity",
            "scheme": scheme,
            "alpha": ALPHA,
            "cell": cell,
            "dt": dt,
            "value": r.eta_eff,
            "stderr": r.eta_stderr,
            "value2": np.nan,
            "stderr2": np.nan,
            "mcs_over_lambda": r.extra["mcs_over_lambda"],
            # cost per unit of physical time: particles / time step (both in lambda units)
            "work_per_time": cfg.particles / dt,
            "particle_steps": r.particle_steps,
            "wall_s": time.perf_counter() - t0,
        }
        _append(path, row)
        logging.info("%s", {k: v for k, v in row.items() if k != "kind"})
    for scheme, alpha, dt in itertools.product(schemes, sorted(MD_HCS), hcs_dts):
        if _key("hcs", scheme, alpha, HCS_CELL, dt) in done:
            continue
        m = round(HCS_BOX / HCS_CELL)
        cfg = DSMCConfig(
            Scene(alpha, 3, L=HCS_BOX),
            PPC * m**3,
            cell_size=HCS_CELL,
            dt=dt,
            seed=1,
            collisions=scheme,
        )
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            h = run_hcs(cfg, HCS_TAU)
        row = {
            "kind": "hcs",
            "scheme": scheme,
            "alpha": alpha,
            "cell": HCS_CELL,
            "dt": dt,
            "value": h.dlnT_dtau,
            "stderr": h.dlnT_dtau_stderr,
            "value2": h.a2,
            "stderr2": h.a2_stderr,
            "mcs_over_lambda": h.extra["mcs_over_lambda"],
            "work_per_time": cfg.particles / dt,
            "particle_steps": h.cost["particle_steps"],
            "wall_s": time.perf_counter() - t0,
        }
        _append(path, row)
        logging.info("%s", {k: v for k, v in row.items() if k != "kind"})
    report(out)


def report(out: str) -> None:
    ds = read_dataset(out)
    eta_star = 1.0122883  # Navier-Stokes eta*(0.95, d = 2), for orientation
    print("viscosity (alpha 0.95, disks): scheme, cell, dt, eta_eff +- stderr, vs eta*,")
    print("  MCS / lambda, particles per unit time step (relative work)")
    v = ds.where(ds["kind"] == "viscosity", drop=True)
    for i in range(v.sizes["run"]):
        r = {k: v[k].values[i] for k in v.data_vars}
        print(
            f"  {r['scheme']:<8}{float(r['cell']):>6.3f}{float(r['dt']):>8.4f}"
            f"{float(r['value']):>9.4f} +- {float(r['stderr']):.4f}"
            f"{float(r['value']) / eta_star - 1:>+9.2%}{float(r['mcs_over_lambda']):>8.3f}"
            f"{float(r['work_per_time']):>12.3g}"
        )
    h = ds.where(ds["kind"] == "hcs", drop=True)
    print("HCS (hard spheres): scheme, alpha, dt, dlnT/dtau (z vs MD), a2 (z vs MD), MCS")
    for i in range(h.sizes["run"]):
        r = {k: h[k].values[i] for k in h.data_vars}
        md = MD_HCS[round(float(r["alpha"]), 6)]
        z1 = (float(r["value"]) - md[0]) / np.hypot(float(r["stderr"]), md[1])
        z2 = (float(r["value2"]) - md[2]) / np.hypot(float(r["stderr2"]), md[3])
        print(
            f"  {r['scheme']:<8}{float(r['alpha']):>5.2f}{float(r['dt']):>7.3f}"
            f"{float(r['value']):>10.5f} ({z1:+.1f} sigma){float(r['value2']):>9.4f} "
            f"({z2:+.1f} sigma){float(r['mcs_over_lambda']):>7.3f}"
        )


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="step", required=True)
    c = sub.add_parser("compute")
    c.add_argument("--schemes", nargs="+", default=sorted(COLLISION_SCHEMES))
    c.add_argument("--cells", type=float, nargs="+", default=[0.5, 0.25])
    c.add_argument("--dts", type=float, nargs="+", default=[0.15, 0.075, 0.0375])
    c.add_argument("--hcs-dts", type=float, nargs="+", default=[0.15, 0.05], dest="hcs_dts")
    c.add_argument("--seeds", type=int, default=4)
    c.add_argument("--tau", type=float, default=40.0)
    c.add_argument("--quick", action="store_true", help="tiny settings (smoke test)")
    c.add_argument("--out", default="docs/data/collision_schemes.nc")
    q = sub.add_parser("report")
    q.add_argument("path")
    args = p.parse_args(argv)
    if args.step == "report":
        report(args.path)
        return
    if args.quick:
        args.cells, args.dts, args.hcs_dts, args.seeds, args.tau = [1.0], [0.15], [], 2, 6.0
    compute(args.schemes, args.cells, args.dts, args.hcs_dts, args.seeds, args.tau, args.out)


if __name__ == "__main__":
    main()
