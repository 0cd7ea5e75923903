"""Shipped robot models: DH tables compiled into the engine and URDF files in the package."""

from __future__ import annotations

import tomllib
from pathlib import Path

from vsplan._core import Robot, load_model, model_names

_DATA = Path(__file__).resolve().parent / "data" / "models"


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
    return sorted(set(model_names()) | set(_urdf_models()))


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
    if name in model_names():
        return load_model(name)
    table = _urdf_models()
    if name in table:
        e = table[name]
        return Robot.from_urdf(e["urdf"], e["base_link"], e["tip_link"])
    raise ValueError(f"name: no shipped robot model {name!r}; known: {', '.join(names())}")
