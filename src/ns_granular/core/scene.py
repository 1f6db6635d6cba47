r"""The physical set-up of a run: gas, box and initial condition, derived once.

A :class:`Scene` holds what is physical and nothing numerical: the coefficient of
restitution, the dimension, the transport-coefficient set, the side of the periodic
box and the initial condition.  Everything that follows from them (the critical sizes
of the shear and clustering instabilities, the box in scaled units ``l_M`` and its
wave number ``k_m``) is computed once and cached.  Every model's configuration holds a
Scene plus its own numerical options, and every output stores the Scene in its
metadata (:meth:`Scene.as_dict`, :meth:`Scene.from_dict`).

Units: ``L`` and the critical sizes are in mean free paths
:math:`\lambda = 1/(\sqrt 2 n_H S_d)`; ``l_M`` is in the scaled length of eq. (3.1);
``k_m = 2\pi/l_M`` in its inverse.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar, Literal, overload

from ns_granular.core.names import INITIAL_CONDITION_NAMES
from ns_granular.core.registry import registry
from ns_granular.core.theory import critical_length_for, longitudinal_critical_length_for
from ns_granular.core.transport import TransportCoefficients, transport_coefficients
from ns_granular.core.units import l_per_lambda
from ns_granular.core.validate import check_alpha, check_dim, check_integer, check_positive

if TYPE_CHECKING:
    from ns_granular.core.theory import FreeShearTheory, WeaklyNonlinearShear

__all__ = [
    "INITIAL_CONDITIONS",
    "AnalyticShear",
    "GivenState",
    "HCSMode",
    "HCSNoise",
    "InitialCondition",
    "Scene",
    "SceneBacked",
]

#: Relative mismatch tolerated between a given L and L_over_Lc (round trips of output).
BOX_CONSISTENCY = 1e-9
#: Fraction of L_c of the DSMC's default homogeneous-cooling box (below the instability).
HCS_BOX_FRACTION = 0.8
#: Box side of an elastic gas (no critical size) in the DSMC's default scene, in lambda.
ELASTIC_BOX = 20.0


# ----------------------------------------------------------------- initial conditions
@dataclass(frozen=True)
class InitialCondition:
    """Base of the initial conditions: a description, which each model turns into its own
    starting state (the PDE models: :func:`ns_granular.navier_stokes.initial.initial_state`)."""

    kind: ClassVar[str] = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description, with its ``kind``."""
        return {"kind": self.kind, **dataclasses.asdict(self)}


@dataclass(frozen=True)
class HCSNoise(InitialCondition):
    """The HCS plus band-limited Gaussian noise of rms ``amplitude`` in every field.

    Attributes
    ----------
    amplitude
        Rms perturbation of each field (velocities in thermal units), > 0.
    seed
        Seed of the noise; the same seed gives the same state.
    """

    kind: ClassVar[str] = "hcs_noise"
    amplitude: float = 1e-3
    seed: int = 0

    def __post_init__(self) -> None:
        check_positive(self.amplitude, "amplitude")
        check_integer(self.seed, "seed", minimum=0)


@dataclass(frozen=True)
class HCSMode(InitialCondition):
    """The HCS plus ``amplitude * sin(2 pi m . x / L)`` in one field."""

    kind: ClassVar[str] = "hcs_mode"
    field: str = "uy"
    amplitude: float = 1e-6
    mode: tuple[int, ...] = (1,)


@dataclass(frozen=True)
class AnalyticShear(InitialCondition):
    """The paper's small-amplitude free shear state (flow along y)."""

    kind: ClassVar[str] = "analytic_shear"


@dataclass(frozen=True)
class GivenState(InitialCondition):
    """A given py-pde state (its grid must match the run's)."""

    kind: ClassVar[str] = "given"
    state: Any = field(default=None, compare=False, repr=False)

    def as_dict(self) -> dict[str, Any]:
        """Its ``kind`` only: a given state is not stored in metadata."""
        return {"kind": self.kind}


#: Initial conditions by kind (for :meth:`Scene.from_dict`).
INITIAL_CONDITIONS: dict[str, type[InitialCondition]] = registry(
    "initial-condition",
    INITIAL_CONDITION_NAMES,
    {c.kind: c for c in (HCSNoise, HCSMode, AnalyticShear, GivenState)},
)


# ----------------------------------------------------------------------------- scene
@dataclass(frozen=True)
class Scene:
    """Gas, box and initial condition of a run.

    Parameters
    ----------
    alpha
        Coefficient of restitution in (0, 1].
    dim
        Dimension: 2 (hard disks) or 3 (hard spheres).
    L
        Box side in mean free paths.  Give ``L`` or ``L_over_Lc`` (or neither, for a
        scene without a box, such as the start of a branch); the other is derived.
    L_over_Lc
        Box side over the critical size of the shear instability.
    coefficients
        Transport-coefficient set (:data:`ns_granular.core.transport.COEFFICIENT_MODELS`).
    initial
        Initial condition (HCS + seeded noise by default).

    Examples
    --------
    >>> s = Scene(0.95, 2, L=39.0)
    >>> round(s.L_over_Lc, 4), round(s.L_c, 3)
    (1.2051, 32.364)
    """

    alpha: float
    dim: int
    _: dataclasses.KW_ONLY
    L: float | None = None
    L_over_Lc: float | None = None
    coefficients: str = "granular"
    initial: InitialCondition = field(default_factory=HCSNoise)

    def __post_init__(self) -> None:
        check_alpha(self.alpha)
        check_dim(self.dim)
        object.__setattr__(self, "alpha", float(self.alpha))
        transport_coefficients(self.alpha, self.dim, model=self.coefficients)  # validates
        if not isinstance(self.initial, InitialCondition):
            msg = f"initial must be an InitialCondition, got {self.initial!r}"
            raise ValueError(msg)
        L, ratio = self.L, self.L_over_Lc
        if L is not None:
            L = check_positive(L, "L")
        if ratio is not None:
            ratio = check_positive(ratio, "L_over_Lc")
            if self.L_c is None:
                msg = (
                    f"alpha = {self.alpha} (elastic) has no shear instability, so L_over_Lc "
                    f"is undefined; give the box as L (in mean free paths)"
                )
                raise ValueError(msg)
        if L is not None and ratio is not None:
            if self.L_c is not None and not math.isclose(
                L / self.L_c, ratio, rel_tol=BOX_CONSISTENCY
            ):
                msg = (
                    f"L = {L} and L_over_Lc = {ratio} disagree (L/L_c = {L / self.L_c:.10g}); "
                    f"give only one of them"
                )
                raise ValueError(msg)
        elif ratio is not None:
            assert self.L_c is not None
            L = ratio * self.L_c
        elif L is not None and self.L_c is not None:
            ratio = L / self.L_c
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "L_over_Lc", ratio)

    # ------------------------------------------------------------------ derived, cached
    @cached_property
    def transport(self) -> TransportCoefficients:
        """The reduced transport coefficients of the gas."""
        return transport_coefficients(self.alpha, self.dim, model=self.coefficients)

    @cached_property
    def L_c(self) -> float | None:
        """Critical box size of the shear instability in lambda (None if elastic)."""
        if self.transport.zeta_star <= 0:
            return None
        return critical_length_for(self.transport)

    @cached_property
    def L_c_longitudinal(self) -> float | None:
        """Critical size of the clustering instability in lambda (None if none exists)."""
        if self.transport.zeta_star <= 0:
            return None
        return longitudinal_critical_length_for(self.transport)

    @cached_property
    def shear_theory(self) -> FreeShearTheory | None:
        """The paper's free shear state of this box, or None where the theory does not
        apply (no box, L/L_c <= 1, A >= 1, the density mode at 2 k_m unstable)."""
        if not self.has_box:
            return None
        try:
            return self.theory("paper")
        except ValueError:
            return None

    @overload
    def theory(self, kind: Literal["paper"] = "paper", *, warn: bool = True) -> FreeShearTheory: ...
    @overload
    def theory(self, kind: Literal["wnl"], *, warn: bool = True) -> WeaklyNonlinearShear: ...
    @overload
    def theory(self, kind: str, *, warn: bool = True) -> FreeShearTheory | WeaklyNonlinearShear: ...

    def theory(
        self, kind: str = "paper", *, warn: bool = True
    ) -> FreeShearTheory | WeaklyNonlinearShear:
        """The analytic free shear state of this gas and box, with the scene's own
        coefficient set: ``paper`` (eqs. 3.20-3.26) or ``wnl`` (the consistent weakly
        nonlinear theory, with its paper-normalised amplitude).  The one place a theory
        is built from a scene; raises ValueError where the theory does not apply."""
        from ns_granular.core.theory import free_shear_state, weakly_nonlinear_shear_state

        R = self.ratio()
        if kind == "paper":
            return free_shear_state(
                self.alpha, self.dim, L_over_Lc=R, model=self.coefficients, warn=warn
            )
        if kind == "wnl":
            return weakly_nonlinear_shear_state(
                self.alpha, self.dim, L_over_Lc=R, model=self.coefficients
            )
        msg = f"unknown theory {kind!r}; the theories are 'paper' and 'wnl'"
        raise ValueError(msg)

    @property
    def clusters_at_every_length(self) -> bool:
        """Whether the HCS clusters at every wavelength (kappa* <= mu*, inelastic): then
        there is no clustering length, and no box holds a one-dimensional shear state."""
        c = self.transport
        return c.zeta_star > 0 and c.kappa_star <= c.mu_star

    @cached_property
    def clustering_ratio(self) -> float | None:
        """L_c of the clustering instability over the shear L_c (None if none)."""
        if self.L_c is None or self.L_c_longitudinal is None:
            return None
        return self.L_c_longitudinal / self.L_c

    @property
    def has_box(self) -> bool:
        return self.L is not None

    def box_length(self) -> float:
        """The box side L in mean free paths; a ValueError for a scene without a box."""
        if self.L is None:
            msg = "this scene has no box: give L (mean free paths) or L_over_Lc"
            raise ValueError(msg)
        return self.L

    @cached_property
    def l_M(self) -> float:
        """Box side in scaled units ``l`` (eq. 3.1)."""
        return self.box_length() * l_per_lambda(self.dim)

    @cached_property
    def k_m(self) -> float:
        """Fundamental wave number of the box, per scaled length."""
        return 2 * math.pi / self.l_M

    @cached_property
    def shear_rate(self) -> float:
        r"""Linear growth rate per unit s of the box's shear mode,
        :math:`\zeta^* - \eta^* k_m^2/2` (the scene's coefficients; negative below
        threshold)."""
        c = self.transport
        return c.zeta_star - c.eta_star * self.k_m**2 / 2

    def ratio(self) -> float:
        """L/L_c, raising a clear error where it is undefined."""
        if self.L_over_Lc is None:
            self.box_length()
            msg = f"L/L_c is undefined at alpha = {self.alpha} (no shear instability)"
            raise ValueError(msg)
        return self.L_over_Lc

    def require_shear_box(self) -> float:
        """L/L_c, checked to be above one (a free shear state exists); else ValueError."""
        R = self.ratio()
        if R <= 1:
            msg = (
                f"only the HCS exists at L/L_c = {R:.6g} <= 1 (the shear mode is stable); "
                f"use L/L_c > 1 for a free shear state"
            )
            raise ValueError(msg)
        return R

    # ------------------------------------------------------------------ variants
    def with_box(self, *, L: float | None = None, L_over_Lc: float | None = None) -> Scene:
        """The same gas and initial condition in another box."""
        return dataclasses.replace(self, L=L, L_over_Lc=L_over_Lc)

    def with_initial(self, initial: InitialCondition) -> Scene:
        """The same gas and box with another initial condition."""
        return dataclasses.replace(self, initial=initial)

    @classmethod
    def hcs_box(
        cls,
        alpha: float,
        dim: int,
        cell_size: float,
        *,
        fraction: float = HCS_BOX_FRACTION,
        coefficients: str = "granular",
    ) -> Scene:
        """The DSMC's default homogeneous-cooling box: ``fraction`` of L_c, whole cells.

        Below the shear instability the HCS stays homogeneous.  The side is rounded to a
        whole number of cells of ``cell_size`` (lambda); an elastic gas (no L_c) gets
        ``ELASTIC_BOX``.  Raises if the rounding would reach L_c.
        """
        check_positive(cell_size, "cell_size")
        gas = cls(alpha, dim, coefficients=coefficients)
        target = ELASTIC_BOX if gas.L_c is None else fraction * gas.L_c
        cells = max(1, round(target / cell_size))
        scene = gas.with_box(L=cells * cell_size)
        if gas.L_c is not None and scene.L_over_Lc is not None and scene.L_over_Lc >= 1:
            msg = (
                f"cell_size = {cell_size} lambda is too coarse for a homogeneous-cooling "
                f"box below L_c = {gas.L_c:.4g} lambda: {cells} cell(s) give "
                f"L/L_c = {scene.L_over_Lc:.3g} >= 1, where the shear instability sets in; "
                f"use cell_size < {fraction * gas.L_c / 2:.3g} or give L explicitly"
            )
            raise ValueError(msg)
        return scene

    # ------------------------------------------------------------------ serialisation
    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (stored in every output's metadata)."""
        return {
            "alpha": self.alpha,
            "dim": self.dim,
            "L": self.L,
            "L_over_Lc": self.L_over_Lc,
            "coefficients": self.coefficients,
            "initial": self.initial.as_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scene:
        """Inverse of :meth:`as_dict` (a given state cannot be restored from metadata)."""
        init = dict(data.get("initial") or {"kind": HCSNoise.kind})
        kind = init.pop("kind")
        from ns_granular.core.registry import lookup

        ic_cls = lookup(INITIAL_CONDITIONS, kind, "initial condition")
        if "mode" in init:
            init["mode"] = tuple(init["mode"])
        return cls(
            data["alpha"],
            data["dim"],
            L=data.get("L"),
            L_over_Lc=data.get("L_over_Lc"),
            coefficients=data.get("coefficients", "granular"),
            initial=ic_cls(**init),
        )

    def describe(self) -> str:
        """One line for titles and logs."""
        box = "no box" if self.L is None else f"L = {self.L:.4g} lambda"
        if self.L_over_Lc is not None:
            box += f" (L/L_c = {self.L_over_Lc:.4g})"
        return f"alpha = {self.alpha:g}, d = {self.dim}, {box}"


class SceneBacked:
    """Mixin of the run configurations that hold a ``scene``: its gas and box, read-only."""

    scene: Scene

    @property
    def alpha(self) -> float:
        return self.scene.alpha

    @property
    def dim(self) -> int:
        return self.scene.dim

    @property
    def L(self) -> float:
        """Box side in mean free paths (ValueError for a scene without a box)."""
        return self.scene.box_length()
