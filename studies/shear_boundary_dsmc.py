"""The 2D stability boundary of the free shear state, checked with the DSMC (the paper's
second open question, Sec. V): a few seeds on each side of the Navier-Stokes boundary.

The 2D spectrum about the 1D shear state (``studies/shear_stability_2d.py``) turns
unstable at L/L_c 1.568 for alpha 0.95 (hard disks, square box), through an oscillatory
mode that modulates the bands along their length with one wave, :math:`e^{ik_m y}`.
Each seed starts from the paper's shear state (gradient along x, flow along y,
``dsmc.shear.theory_particles``) and records, every ``SAMPLE_TAU`` collisions per
particle, the band modulation: the root-sum-square of the density and flow modes at
the wave vectors :math:`(j k_m, k_m)`, j = -1, 0, 1, the flow over
:math:`\\sqrt{2e}` (e the energy per particle) as :math:`\\tilde\\omega` is defined.
Below the boundary it stays at the particles' noise (the floor below); above, it
grows out of the noise.  The noise of one wave vector is :math:`5/N` in the sum of
squares (1/N from the density, 2/N from each flow component), so the modulation's
floor is :math:`\\sqrt{15/N}`.  Also recorded: the two shear amplitudes (u_y along x,
u_x along y) that tell which state the system reaches.

Also recorded: the complex density modes at those wave vectors, whose spectrum gives
the modulation's period and whether it travels (``studies/shear_beyond_2d.py``).

Alpha 0.95, cells lambda/2, dt 0.1 mean free times, 10 particles per cell: 82,000
(L/L_c 1.4) to 167,000 (2.0) particles.

Commands (each seed resumable from its checkpoint; finished seeds are skipped)::

    for r in 1.4 1.5 1.55 1.6 1.65 1.75 2.0; do
        nice -n 19 python studies/shear_boundary_dsmc.py compute --ratio $r --seeds 4
    done
    nice -n 19 python studies/shear_boundary_dsmc.py compute --ratio 1.75 --first-seed 4 --seeds 2
    python studies/shear_boundary_dsmc.py summary                  # seconds

Data: ``docs/data/shear_boundary_dsmc/R<ratio>_seed_<k>.json`` (one small file per
finished seed, with its settings and provenance; those of 1.4, 2.0 and 1.75 seeds
0-3 hold no density modes); checkpoints of unfinished seeds in
``docs/data/shear_boundary_dsmc/checkpoints`` (not committed).  Runtime on one core of
the development machine: 1.5-3 minutes per seed (1.4 to 2.0), up to twice that beside
other work.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from dsmc.core import DSMCConfig, DSMCSimulation
from dsmc.run import checkpointed_runner
from dsmc.samplers import HCSSampler, Sampler
from dsmc.shear import theory_particles
from ns_granular.core.io import provenance, write_json
from ns_granular.core.scene import Scene

ALPHA = 0.95
CELL = 0.5
DT = 0.1
PER_CELL = 10.0
SAMPLE_TAU = 5.0
TAU_MAX = 3000.0
#: Window (collisions per particle) at the end of a run over which the modulation is
#: averaged, and its growth fitted over the whole run.
LATE_TAU = 300.0
#: N times the noise's sum of squares over the three wave vectors (module docstring).
NOISE_SQUARES = 15.0
ROOT = Path("docs/data/shear_boundary_dsmc")
#: No figure: ``summary`` prints the table.
FIGURE_FILES: tuple[str, ...] = ()


class BandSampler(Sampler):
    """The band modulation and the two shear amplitudes (see the module docstring)."""

    name = "bands"

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        s, L = sim.state, sim.config.L
        k = 2 * math.pi / L
        x, y = s.pos[:, 0], s.pos[:, 1]
        scale = math.sqrt(float(np.mean(np.sum(s.vel**2, axis=1))))  # sqrt(2 e)
        total = 0.0
        density: dict[str, float] = {}
        for j in (-1, 0, 1):
            phase = np.exp(1j * k * (j * x + y))
            mode = complex(np.mean(phase))
            density[f"density_{j}_re"], density[f"density_{j}_im"] = mode.real, mode.imag
            total += abs(mode) ** 2
            for c in (0, 1):
                total += (2 * abs(np.mean(s.vel[:, c] * phase)) / scale) ** 2
        return {
            **density,
            "modulation": math.sqrt(total),
            "shear_x": 2 * abs(np.mean(s.vel[:, 1] * np.exp(1j * k * x))) / scale,
            "shear_y": 2 * abs(np.mean(s.vel[:, 0] * np.exp(1j * k * y))) / scale,
        }


def config(ratio: float, seed: int) -> DSMCConfig:
    """The DSMC of one seed at L/L_c ``ratio``."""
    scene = Scene(ALPHA, 2, L_over_Lc=ratio)
    return DSMCConfig.from_per_cell(scene, PER_CELL, cell_size=CELL, dt=DT, seed=seed)


def run_seed(ratio: float, seed: int, root: Path, tau_max: float) -> dict[str, Any]:
    """One seed to ``tau_max``, resuming its checkpoint."""
    cfg = config(ratio, seed)
    ckpt = root / "checkpoints" / f"R{ratio}_seed_{seed}.npz"
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    bands, hcs = BandSampler(), HCSSampler()
    runner = checkpointed_runner(
        cfg, [bands, hcs], ckpt, sample_every=SAMPLE_TAU, particles=theory_particles
    )
    runner.run(tau_max)
    b = bands.arrays()
    tau, mod = b["tau"], b["modulation"]
    late = tau >= tau[-1] - LATE_TAU
    return {
        "ratio": ratio,
        "seed": seed,
        "particles": cfg.particles,
        "noise_floor": math.sqrt(NOISE_SQUARES / cfg.particles),
        "late_modulation": float(np.median(mod[late])),
        "late_shear_x": float(np.median(b["shear_x"][late])),
        "late_shear_y": float(np.median(b["shear_y"][late])),
        "tau": tau.tolist(),
        "modulation": mod.tolist(),
        "shear_x": b["shear_x"].tolist(),
        "shear_y": b["shear_y"].tolist(),
        # The density modes at (j k_m, k_m), complex: their phase gives the modulation's
        # period along the bands.
        "density_modes": {
            str(j): {part: b[f"density_{j}_{part}"].tolist() for part in ("re", "im")}
            for j in (-1, 0, 1)
        },
        "settings": {
            "alpha": ALPHA,
            "L": cfg.L,
            "L_over_Lc": cfg.scene.ratio(),
            "cell_size": cfg.cell_length,
            "dt": DT,
            "tau_max": tau_max,
        },
        **provenance("studies/shear_boundary_dsmc.py compute"),
    }


def compute(ratio: float, seeds: int, first: int, root: Path, tau_max: float) -> None:
    for seed in range(first, first + seeds):
        out = root / f"R{ratio}_seed_{seed}.json"
        if out.exists():
            continue
        res = run_seed(ratio, seed, root, tau_max)
        write_json(out, res)
        (root / "checkpoints" / f"R{ratio}_seed_{seed}.npz").unlink(missing_ok=True)
        logging.info(
            "L/L_c %s seed %d: late modulation %.4f (noise %.4f)",
            ratio,
            seed,
            res["late_modulation"],
            res["noise_floor"],
        )


def summary(root: Path) -> list[dict[str, Any]]:
    """Per seed: L/L_c, the late band modulation over the noise floor, the shear amplitudes."""
    rows = [json.loads(p.read_text()) for p in sorted(root.glob("R*_seed_*.json"))]
    return [
        {
            "L_over_Lc": r["ratio"],
            "seed": r["seed"],
            "modulation_over_noise": r["late_modulation"] / r["noise_floor"],
            "shear_x": r["late_shear_x"],
            "shear_y": r["late_shear_y"],
        }
        for r in rows
    ]


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compute", help="run the seeds (resumable)")
    c.add_argument("--ratio", type=float, required=True, help="L/L_c")
    c.add_argument("--seeds", type=int, default=4)
    c.add_argument("--first-seed", type=int, default=0, dest="first")
    c.add_argument("--tau-max", type=float, default=TAU_MAX, dest="tau_max")
    c.add_argument("--dir", type=Path, default=ROOT)
    s = sub.add_parser("summary", help="the late modulation per seed (JSON)")
    s.add_argument("--dir", type=Path, default=ROOT)
    args = p.parse_args(argv)
    if args.cmd == "compute":
        compute(args.ratio, args.seeds, args.first, args.dir, args.tau_max)
    else:
        print(json.dumps(summary(args.dir), indent=1))


if __name__ == "__main__":
    main()
