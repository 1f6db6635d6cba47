"""Benchmark: today's DSMC step against an earlier commit's kernels, interleaved.

The machine's speed drifts by up to 1.5x within minutes, so separate runs of
``dsmc_speed.py`` cannot compare two versions.  This script runs both in one
process, in alternating short rounds on the same configuration (the benchmark's:
2D, dt 0.15, 30 per cell, HCS sampling every 7 steps), and prints the per-round
ratios.  The old version is the commit's ``src/dsmc/kernels.py`` (the move, sort and
collision kernels, and its sampling path, which applied the pending rescale before
taking the moments) driven by today's step; today's ``parallel`` option runs too.

Command::

    python benchmarks/dsmc_kernels_ab.py --commit c7999ac    # about 2 minutes
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import dsmc.core as core
from dsmc.core import DSMCSimulation
from dsmc.samplers import HCSSampler

sys.path.insert(0, str(Path(__file__).parent))
from dsmc_speed import SAMPLE_EVERY_STEPS, config

KERNELS = ("move_and_index", "scatter_by_cell", "collide_cells")
TODAY = {k: getattr(core, k) for k in KERNELS}
ROUNDS = 12


def old_kernels(commit: str, folder: str) -> ModuleType:
    """The commit's ``dsmc.kernels``, compiled without the on-disk cache."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(
        ["git", "show", f"{commit}:src/dsmc/kernels.py"],
        cwd=root,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = Path(folder) / "old_kernels.py"
    path.write_text(source.replace("cache=True", "cache=False"))
    spec = importlib.util.spec_from_file_location("old_kernels", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _OldSampling(HCSSampler):
    """The commit's HCS sampling path: up to c7999ac it applied the pending rescale and
    then took the moments (``speed_moments`` of the velocities alone); later commits
    take them as today."""

    def __init__(self, kernels: ModuleType) -> None:
        super().__init__()
        self.kernels = kernels
        moments = kernels.speed_moments.py_func
        self.applies_rescale = len(inspect.signature(moments).parameters) == 1

    def measure(self, sim: DSMCSimulation) -> dict[str, Any]:
        if not self.applies_rescale:
            return super().measure(sim)
        m2, m4 = self.kernels.speed_moments(sim.state.vel)
        return {"m2": m2, "m4": m4}


def _use(kernels: ModuleType | None) -> None:
    for k in KERNELS:
        setattr(core, k, TODAY[k] if kernels is None else getattr(kernels, k))


def _round(variant: str, run: tuple, steps: int, old: ModuleType) -> float:
    sim, sampler = run
    _use(old if variant == "old" else None)
    t0 = time.perf_counter()
    for k in range(steps):
        sim.step()
        if k % SAMPLE_EVERY_STEPS == 0:
            sampler.sample(sim)
    return steps * sim.config.particles / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--commit", required=True, help="the earlier version (a git commit)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        old = old_kernels(args.commit, folder)
        print(f"particle-steps/s with HCS sampling, {ROUNDS} interleaved rounds")
        for n, steps in ((200_000, 28), (1_000_000, 7)):
            runs = {}
            for variant in ("old", "serial", "parallel"):
                _use(old if variant == "old" else None)
                sim = DSMCSimulation(config(n, parallel=variant == "parallel"))
                runs[variant] = (sim, _OldSampling(old) if variant == "old" else HCSSampler())
                _round(variant, runs[variant], 2, old)  # compile
            rates: dict[str, list[float]] = {v: [] for v in runs}
            for _ in range(ROUNDS):
                for variant, run in runs.items():
                    rates[variant].append(_round(variant, run, steps, old))
            _use(None)
            medians = {v: statistics.median(x) for v, x in rates.items()}
            new_old = [b / a for a, b in zip(rates["old"], rates["serial"], strict=True)]
            par = [b / a for a, b in zip(rates["serial"], rates["parallel"], strict=True)]
            print(
                f"N = {n:.0e}: {args.commit} {medians['old']:.3g}, today serial "
                f"{medians['serial']:.3g}, parallel {medians['parallel']:.3g} (medians); "
                f"serial/old per round {statistics.median(new_old):.2f} "
                f"[{min(new_old):.2f}-{max(new_old):.2f}], parallel/serial "
                f"{statistics.median(par):.2f} [{min(par):.2f}-{max(par):.2f}]"
            )


if __name__ == "__main__":
    main()
