"""Ships the top-level ``data/`` tree inside the wheel as the package ``jaxclutter._data``.

Everything else is in ``pyproject.toml``; setuptools merges the two. ``jaxclutter.utils.data``
reads the files from ``data/`` in a checkout and from ``jaxclutter/_data`` when installed. Each
folder under ``data/`` is listed as a (data-only) subpackage, so setuptools copies its files.
"""

from pathlib import Path

from setuptools import find_packages, setup

DATA = Path(__file__).resolve().parent / "data"
PATTERNS = ["*.json", "*.md", "*.csv", "*.npz", "*.urdf"]
SKIP = {"runs", "__pycache__"}  # local outputs (git-ignored), never shipped
DATA_PACKAGES = ["jaxclutter._data"] + sorted(
    "jaxclutter._data." + ".".join(p.relative_to(DATA).parts)
    for p in DATA.rglob("*") if p.is_dir() and not SKIP & set(p.relative_to(DATA).parts))

setup(
    packages=find_packages(include=["jaxclutter", "jaxclutter.*"]) + DATA_PACKAGES,
    package_dir={"jaxclutter._data": "data"},
    package_data={pkg: PATTERNS for pkg in DATA_PACKAGES},
)
