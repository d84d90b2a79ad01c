"""Where the project's data folders (`robots/`, `hub_cards/`) are, installed editable or as a wheel."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def data_dir(name: str) -> Path:
    """`<name>/` of the source tree (editable installs), else the copy a wheel installs under
    `<prefix>/share/uncgrasp/<name>`; `UNCGRASP_<NAME>_DIR` overrides both."""
    override = os.environ.get(f"UNCGRASP_{name.upper()}_DIR")
    if override:
        return Path(override)
    source = Path(__file__).resolve().parent.parent / name
    return source if source.is_dir() else Path(sys.prefix) / "share" / "uncgrasp" / name
