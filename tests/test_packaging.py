"""Packaging: the numpyro models in models/ install as ``superstat.models``.

pyproject.toml lists the packages by hand (setuptools cannot discover a
package whose folder is mapped elsewhere), so this checks that the list names
every package folder, and that nothing installs as a top-level ``models``.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_lists_every_package_folder():
    tomllib = pytest.importorskip("tomllib")
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-dir"] == {"superstat.models": "models"}
    folders = {".".join(p.parent.relative_to(ROOT).parts)
               for p in ROOT.glob("superstat/**/__init__.py")}
    folders |= {"superstat.models." + ".".join(p.parent.relative_to(ROOT / "models").parts)
                for p in ROOT.glob("models/*/**/__init__.py")}
    assert set(conf["packages"]) == folders | {"superstat.models"}
    assert not any(p == "models" or p.startswith("models.") for p in conf["packages"])


def test_models_import_under_the_package_name():
    import superstat.models
    from superstat.models import beck_marginal, observations

    assert superstat.models.__name__ == "superstat.models"
    assert observations.__name__ == "superstat.models.observations"
    assert beck_marginal.__module__ == "superstat.models.beck"
