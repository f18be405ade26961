"""The one way to reach the project's hand-typed data files (host-side).

The files live in ``data/`` at the top of a source checkout; the wheel carries the same tree as the
package ``jaxclutter._data`` (see ``pyproject.toml``). :func:`data_path` finds a file in either, so
library code never builds a path from ``__file__`` and works from an installed wheel in any folder.
"""

from __future__ import annotations

import functools
import json
from importlib import resources
from pathlib import Path
from typing import Any


@functools.lru_cache(maxsize=1)
def data_root() -> Path:
    """Folder of the data files: ``data/`` of a source checkout, else the installed ``jaxclutter/_data``."""
    pkg = Path(__file__).resolve().parents[1]
    checkout = pkg.parent / "data"
    if (checkout / "robots").is_dir():
        return checkout
    installed = Path(str(resources.files("jaxclutter") / "_data"))
    if (installed / "robots").is_dir():
        return installed
    raise FileNotFoundError(f"jaxclutter data folder not found (looked in {checkout} and {installed})")


def data_path(*parts: str) -> Path:
    """Path of a data file, e.g. ``data_path("robots", "jaco2.json")``; FileNotFoundError names it if missing."""
    path = data_root().joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"jaxclutter data file {'/'.join(parts)} is missing (looked for {path})")
    return path


def read_json(*parts: str) -> Any:
    """Parsed JSON of a data file; a ValueError names the file when it is not valid JSON."""
    path = data_path(*parts)
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"jaxclutter data file {path} is not valid JSON: {err}") from None
