"""Ships the top-level ``data/`` tree inside the wheel as the package ``jaxclutter._data``.

Everything else is in ``pyproject.toml``; setuptools merges the two. ``jaxclutter.utils.data``
reads the files from ``data/`` in a checkout and from ``jaxclutter/_data`` when installed.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["jaxclutter", "jaxclutter.*"]) + ["jaxclutter._data"],
    package_dir={"jaxclutter._data": "data"},
    package_data={"jaxclutter._data": ["**/*.json", "**/*.md", "**/*.csv", "**/*.npz"]},
)
