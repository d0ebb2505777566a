"""Package layout; everything else is in pyproject.toml.

The numpyro models live in the top-level folder ``models/`` and install as
``superstat.models`` (never as a top-level ``models``). setuptools cannot
discover a package whose folder is mapped elsewhere, so the mapped package is
added here to the discovered ``superstat`` packages: a new subpackage of
``superstat/`` needs no entry of its own.
"""

from pathlib import Path

from setuptools import find_packages, setup

HERE = str(Path(__file__).resolve().parent)
PACKAGE_DIR = {"superstat.models": "models"}
PACKAGES = find_packages(HERE, include=["superstat", "superstat.*"]) + [
    "superstat." + p for p in find_packages(HERE, include=["models", "models.*"])
]

if __name__ == "__main__":
    setup(packages=PACKAGES, package_dir=PACKAGE_DIR)
