"""Output: atomic netCDF writes and the metadata every output carries."""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import asdict, fields, is_dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

import numpy as np
import xarray as xr

from ns_granular.core.version import version

logger = logging.getLogger(__name__)

__all__ = [
    "MEAN_FREE_PATH",
    "SCALED_LENGTH",
    "VARIABLE_ATTRS",
    "annotate",
    "append_dataset",
    "atomic_write_bytes",
    "check_output_path",
    "metadata",
    "provenance",
    "read_dataset",
    "write_dataset",
    "write_json",
]

NETCDF_ENGINE: Final = "h5netcdf"

_SCALED = "scaled length l of eq. (3.1)"
#: The units of lengths: the scaled length l of eq. (3.1) (the PDEs') and the mean free
#: path lambda = 1/(sqrt(2) n_H S_d) (the DSMC's); both are ratios, so no UDUNITS name.
SCALED_LENGTH = "l (scaled length, eq. 3.1)"
MEAN_FREE_PATH = "lambda (mean free path)"
#: CF ``units`` and ``long_name`` of every variable and coordinate the package writes
#: ("1" is dimensionless).  :func:`write_dataset` fills them in; names are matched after
#: removing the ``binned_`` / ``field_`` prefixes of the DSMC samplers.
VARIABLE_ATTRS: dict[str, tuple[str, str]] = {
    "s": ("1", "scaled time s of eq. (3.2)"),
    "tau": ("1", "collisions per particle (counted)"),
    "tau_approx": ("1", "collisions per particle, approximate: (2+d) s / 2, exact in the HCS"),
    "x": (SCALED_LENGTH, f"position along x in the {_SCALED}"),
    "y": (SCALED_LENGTH, f"position along y in the {_SCALED}"),
    "field": ("1", "field name: n/n_H, u_x/sqrt(theta/m), u_y/sqrt(theta/m), T/theta"),
    "snapshot_s": ("1", "scaled time s of the field snapshot"),
    "snapshots": ("1", "theta-rescaled fields at the snapshot times"),
    "final": ("1", "theta-rescaled fields at the end of the run"),
    "fields": ("1", "theta-rescaled fields n/n_H, u/sqrt(theta/m), T/theta"),
    "point": ("1", "index of the branch point"),
    "x_slab": (MEAN_FREE_PATH, "slab centre along the gradient in mean free paths (u ~ sin k_m x)"),
    "profile_n": ("1", "DSMC density over its mean, aligned, averaged over the window"),
    "profile_T": ("1", "DSMC temperature over theta, aligned, averaged over the window"),
    "profile_u": ("1", "DSMC flow velocity over sqrt(theta/m), aligned, averaged"),
    "profile_Txx_over_T": ("1", "DSMC T_xx/T (gradient direction), aligned, averaged"),
    "profile_Tyy_over_T": ("1", "DSMC T_yy/T (flow direction), aligned, averaged"),
    "mode": ("1", "index of the eigenvalue, largest real part first"),
    "seed": ("1", "seed of the run"),
    "bin_x": ("1", "index of the sampling bin along x"),
    "bin_y": ("1", "index of the sampling bin along y"),
    "A_n": ("1", "density amplitude A_n = -2 <(n - 1) cos 2 k_m x'>"),
    "A_T": ("1", "temperature amplitude A_T = 2 <(T - 1) cos 2 k_m x'>"),
    "omega_tilde": ("1", "velocity amplitude over sqrt(2 theta / m)"),
    "cooling_ratio": ("1", "cooling-rate ratio zeta*_S / zeta*"),
    "energy_ratio": ("1", "energy per particle over d theta / 2"),
    "direction": ("1", "direction of the shear flow before rotation (x or y)"),
    "phase": (SCALED_LENGTH, f"shift x0 of u_y ~ sin k_m (x - x0), in the {_SCALED}"),
    "state": ("1", "state label: hcs, shear, vortex or other"),
    "rho_2km_0": ("1", "|rho_k| of the density at k = (2 k_m, 0)"),
    "rho_0_2km": ("1", "|rho_k| of the density at k = (0, 2 k_m)"),
    "rho_km_km": ("1", "|rho_k| of the density at k = (k_m, k_m)"),
    "beta": ("1", "beta = d ln theta / ds"),
    "mass": ("1", "mean of n/n_H over the box"),
    "momentum_x": ("1", "mean of n u_x over the box, thermal units"),
    "momentum_y": ("1", "mean of n u_y over the box, thermal units"),
    "mean_nT": ("1", "mean of n T over the box (one by construction)"),
    "L_over_Lc": ("1", "box side over the shear critical size L_c"),
    "residual": ("1", "max-norm residual of the steady equations, per unit s"),
    "eig_real": ("1", "real part of a leading eigenvalue of the Jacobian, per unit s"),
    "eig_imag": ("1", "imaginary part of a leading eigenvalue, per unit s"),
    "stable": ("1", "1 if the leading eigenvalue is negative"),
    "tangent_R": ("1", "dR/ds of the continuation tangent"),
    "theta": ("1", "granular temperature theta over the initial temperature T0"),
    "log_theta": ("1", "ln(theta / T0)"),
    "theta_over_TH": ("1", "theta over Haff's law T_H (eq. 2.11)"),
    "energy_per_particle": ("1", "kinetic energy per particle in simulation units m T0"),
    "v4_moment": ("1", "<v^4> in simulation units T0^2 / m^2"),
    "a2": ("1", "fourth cumulant a2 = <v^4> / (d (d+2) T^2) - 1"),
    "physical_time": ("1", "physical time in mean free times of the initial state"),
    "log_scale": ("1", "ln of the cumulated velocity rescaling factor"),
    "rate": ("1", "decay rate of the shear wave per unit scaled time s"),
    "n": ("1", "density over the mean density"),
    "ux": ("1", "flow velocity u_x over sqrt(T0 / m)"),
    "uy": ("1", "flow velocity u_y over sqrt(T0 / m)"),
    "T": ("1", "temperature over T0"),
    "txx": ("1", "local P_xx/(n T): the normal stress along the gradient"),
    "tyy": ("1", "local P_yy/(n T): the normal stress along the flow"),
}


def annotate(ds: xr.Dataset) -> list[str]:
    """Fill in ``units`` and ``long_name`` from :data:`VARIABLE_ATTRS`; return unknown names.

    Attributes already set are kept.  ``<name>_stderr`` is the standard error of
    ``<name>``, in its units.  A name not in the table gets ``units = "1"`` and
    ``long_name`` = its name, and is returned so that tests can flag it.
    """
    unknown = []
    for name in [*ds.data_vars, *ds.coords]:
        key = str(name)
        for prefix in ("binned_", "field_"):
            key = key.removeprefix(prefix)
        base = key.removesuffix("_stderr")
        units, long_name = VARIABLE_ATTRS.get(base, ("1", str(name)))
        if base != key:
            long_name = f"standard error of the {long_name}"
        if base not in VARIABLE_ATTRS:
            unknown.append(str(name))
        attrs = ds[name].attrs
        attrs.setdefault("units", units)
        attrs.setdefault("long_name", long_name)
    return unknown


def _config_params(config: Any) -> dict[str, Any]:
    """The configuration's fields, a Scene replaced by its JSON-friendly description."""
    if not (is_dataclass(config) and not isinstance(config, type)):
        return {}
    params: dict[str, Any] = {}
    for f in fields(config):
        value = getattr(config, f.name)
        as_dict = getattr(value, "as_dict", None)
        if is_dataclass(value) and callable(as_dict):
            params[f.name] = as_dict()
        elif is_dataclass(value) and not isinstance(value, type):
            params[f.name] = asdict(value)
        else:
            params[f.name] = value
    return params


def metadata(config: Any, **extra: Any) -> dict[str, str | int | float]:
    """Flat attrs for a dataset: the config (also as JSON), the scene, version, extras.

    netCDF attributes must be scalars or strings, so ``None`` becomes ``"none"``,
    booleans become integers and nested values JSON strings.  A configuration's Scene
    is also flattened (``alpha``, ``dim``, ``L``, ``L_over_Lc``, ...), with its initial
    condition only for a run that starts from it (a configuration whose class sets
    ``starts_from_scene_initial``: time integration; Newton and the DSMC have starts of
    their own), and every output records when and by which command line it was made.
    """
    params = _config_params(config)
    scene = params.get("scene")
    flat = dict(scene) if isinstance(scene, dict) else {}
    initial = flat.pop("initial", None)
    if isinstance(initial, dict) and getattr(config, "starts_from_scene_initial", False):
        # e.g. the seed and amplitude of the initial noise
        flat.update({f"initial_{k}" if k == "kind" else k: v for k, v in initial.items()})
    attrs: dict[str, str | int | float] = {
        "ns_granular_version": version(),
        "config_json": json.dumps(params, sort_keys=True, default=str),
        "config_type": type(config).__name__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command_line": " ".join(sys.argv),
    }
    for key, value in {**flat, **params, **extra}.items():
        if value is None:
            attrs[key] = "none"
        elif isinstance(value, bool):
            attrs[key] = int(value)
        elif isinstance(value, int | float | str):
            attrs[key] = value
        else:
            attrs[key] = json.dumps(value, default=str)
    return attrs


def check_output_path(
    path: str | os.PathLike[str], option: str, *, directory: bool = False
) -> Path:
    """Check before a run that ``path`` can be written; raise ValueError naming ``option``.

    A file path must not be a folder and its parent folder must exist and be writable;
    a folder path (``directory``) must be a writable folder or creatable in one.
    """
    target = Path(path)
    if directory:
        if target.exists() and not target.is_dir():
            msg = f"{option} {path} exists and is not a folder; choose a folder"
            raise ValueError(msg)
        parent = target if target.exists() else target.parent
    else:
        if target.is_dir():
            msg = f"{option} {path} is a folder; give a file name"
            raise ValueError(msg)
        parent = target.parent
    parent = parent if str(parent) else Path(".")
    if not parent.is_dir():
        msg = f"{option} {path}: the folder {parent} does not exist; create it first"
        raise ValueError(msg)
    if not os.access(parent, os.W_OK | os.X_OK):
        msg = f"{option} {path}: the folder {parent} is not writable"
        raise ValueError(msg)
    return target


def _umask_mode() -> int:
    """File mode 0o666 less the process umask (what a plain ``open`` would give)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename.

    The temporary file, ``.<name>.<host>.<pid>.<random>.tmp`` beside the target, is this
    process's own: several processes may write one target at once (the last rename
    wins, every reader sees a whole file).  Temporary files that a killed write of this
    host left behind (their process is gone) are removed; no other process's are.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_orphans(target)
    own = f".{target.name}.{_HOST}.{os.getpid()}."
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=own, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())  # mkstemp makes 0600; collaborators get the umask
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


#: This host's name in temporary file names (dots would split the name's fields).
_HOST = socket.gethostname().replace(".", "-") or "host"


def _remove_orphans(target: Path) -> None:
    """Remove the temporary files of ``target`` left by dead processes of this host."""
    for tmp in target.parent.glob(f".{target.name}.{_HOST}.*.tmp"):
        pid = tmp.name[len(f".{target.name}.{_HOST}.") :].split(".", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host exists (assumed, where it cannot be asked)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's
        return True
    return True


def provenance(script: str) -> dict[str, str]:
    """When, by which code version and by which command a result file was made."""
    return {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "ns_granular_version": version(),
        "script": script,
    }


def write_json(path: str | os.PathLike[str], payload: dict[str, Any]) -> Path:
    """Save ``payload`` as indented JSON, atomically."""
    return atomic_write_bytes(path, (json.dumps(payload, indent=1) + "\n").encode())


def write_dataset(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Save ``ds`` to netCDF atomically: a crash never leaves a half-written file."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    unknown = annotate(ds)
    if unknown:
        logger.debug("no CF attributes registered for %s", unknown)
    try:
        _strings_as_unicode(ds).to_netcdf(tmp, engine=NETCDF_ENGINE)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _strings_as_unicode(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with its object arrays of strings as fixed-width unicode arrays, which
    every supported xarray writes (2024.1 refuses object dtype)."""
    names = [
        name
        for name, var in ds.variables.items()
        if var.dtype == object and all(isinstance(v, str) for v in np.ravel(var.values))
    ]
    if not names:
        return ds
    out = ds.copy()
    for name in names:
        var = ds.variables[name]
        converted = xr.Variable(var.dims, np.asarray(var.values, dtype=str), var.attrs)
        if name in ds.coords:
            out = out.assign_coords({name: converted})
        else:
            out[name] = converted
    return out


def append_dataset(
    new: xr.Dataset,
    path: str | os.PathLike[str],
    dim: str,
    attrs: Mapping[str, Any] | None = None,
) -> Path:
    """Add ``new`` to the dataset at ``path`` along ``dim`` (a new file if there is none),
    update its attrs with ``attrs`` and save it atomically (:func:`write_dataset`).

    Strings concatenate with new ones of any length: the file's fixed-width encoding,
    which would cut them, is dropped.
    """
    target = Path(path)
    ds = _strings_as_unicode(new)
    if target.exists():
        ds = xr.concat([read_dataset(target).drop_encoding(), ds], dim=dim)
    return write_dataset(ds.assign_attrs(attrs or {}), target)


def read_dataset(path: str | os.PathLike[str]) -> xr.Dataset:
    """Load a dataset written by :func:`write_dataset` fully into memory."""
    with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
        return ds.load()
