"""Shipped robot models: DH tables compiled into the engine and URDF files in the package.

The table of models is the engine's (``shipped_model_names`` / ``load_shipped_model``), which
the C interface reads too: a URDF model is ``data/models/<name>.toml`` (urdf, base_link,
tip_link) beside its URDF file."""

from __future__ import annotations

import tomllib
from pathlib import Path

from vsplan._core import Robot, load_shipped_model, shipped_model_names

_ROOT = Path(__file__).resolve().parent / "data"
_DATA = _ROOT / "models"


def data_dir() -> Path:
    """The package's data folder (models/, scenarios/, scenario_schema.toml)."""
    return _ROOT


def _urdf_models() -> dict[str, dict]:
    """URDF models: ``data/models/<name>.toml`` names the URDF file and its base and tip links."""
    out: dict[str, dict] = {}
    for spec in sorted(_DATA.glob("*.toml")):
        with spec.open("rb") as f:
            entry = tomllib.load(f)
        entry["urdf"] = str((_DATA / entry["urdf"]).resolve())
        out[spec.stem] = entry
    return out


def names() -> list[str]:
    """Names of every shipped model, sorted."""
    return list(shipped_model_names(str(_ROOT)))


def urdf_path(name: str) -> str:
    """Path of the URDF file behind a shipped URDF model."""
    table = _urdf_models()
    if name not in table:
        raise ValueError(f"name: no shipped URDF model {name!r}; URDF models: {', '.join(sorted(table)) or 'none'}")
    return table[name]["urdf"]


def load(name: str) -> Robot:
    """A shipped model by name (see :func:`names`)."""
    if not isinstance(name, str):
        raise ValueError(f"name: expected a model name (str), got {type(name).__name__}")
    return load_shipped_model(name, str(_ROOT))
