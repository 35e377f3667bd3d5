"""The preset grids shipped as TOML files in ``mocap_gym/bench/presets/``."""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path

__all__ = ["preset_names", "preset_path"]


def _presets_dir() -> Path:
    return Path(str(resources.files("mocap_gym.bench") / "presets"))


def preset_names() -> list[str]:
    """Names of the presets shipped in ``mocap_gym/bench/presets/``."""
    return sorted(p.stem for p in _presets_dir().glob("*.toml"))


def preset_path(name: str) -> Path:
    path = _presets_dir() / f"{name}.toml"
    if not path.is_file():
        close = difflib.get_close_matches(name, preset_names(), n=3, cutoff=0.4)
        raise ValueError(
            f"unknown preset {name!r}; presets: {', '.join(preset_names())}"
            + (f" (did you mean {', '.join(close)}?)" if close else "")
        )
    return path
