"""Shipped robot models: DH tables compiled into the engine and URDF files in the package.

The table of models is the engine's (``shipped_model_names`` / ``load_shipped_model``), which
the C interface reads too: a URDF model is ``data/models/<name>.toml`` (urdf, base_link,
tip_link) beside its URDF file."""

from __future__ import annotations

from pathlib import Path

from vsplan._core import Robot, load_shipped_model, shipped_model_names, shipped_model_urdf

_ROOT = Path(__file__).resolve().parent / "data"
_DATA = _ROOT / "models"


def data_dir() -> Path:
    """The package's data folder (models/, scenarios/, scenario_schema.toml)."""
    return _ROOT


def names() -> list[str]:
    """Names of every shipped model, sorted."""
    return list(shipped_model_names(str(_ROOT)))


def urdf_path(name: str) -> str:
    """Path of the URDF file behind a shipped URDF model."""
    return shipped_model_urdf(name, str(_ROOT))


def load(name: str) -> Robot:
    """A shipped model by name (see :func:`names`)."""
    if not isinstance(name, str):
        raise ValueError(f"name: expected a model name (str), got {type(name).__name__}")
    return load_shipped_model(name, str(_ROOT))
