"""Output: atomic netCDF writes and the metadata every output carries."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from dataclasses import asdict, fields, is_dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

import xarray as xr

from ns_granular import __version__

__all__ = [
    "atomic_write_bytes",
    "check_output_path",
    "metadata",
    "read_dataset",
    "write_dataset",
]

NETCDF_ENGINE: Final = "h5netcdf"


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
    is also flattened (``alpha``, ``dim``, ``L``, ``L_over_Lc``, ...), and every output
    records when and by which command line it was made.
    """
    params = _config_params(config)
    scene = params.get("scene")
    flat = dict(scene) if isinstance(scene, dict) else {}
    initial = flat.get("initial")
    if isinstance(initial, dict):  # e.g. the seed and amplitude of the initial noise
        flat.update({f"initial_{k}" if k == "kind" else k: v for k, v in initial.items()})
    attrs: dict[str, str | int | float] = {
        "ns_granular_version": __version__,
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
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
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


def write_dataset(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Save ``ds`` to netCDF atomically: a crash never leaves a half-written file."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine=NETCDF_ENGINE)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def read_dataset(path: str | os.PathLike[str]) -> xr.Dataset:
    """Load a dataset written by :func:`write_dataset` fully into memory."""
    with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
        return ds.load()
