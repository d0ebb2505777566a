"""Packaging: the numpyro models in models/ install as ``superstat.models``.

setup.py maps the folder models/ onto ``superstat.models`` and adds it to the
discovered ``superstat`` packages; nothing installs as a top-level ``models``.
"""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_module():
    spec = importlib.util.spec_from_file_location("superstat_setup", ROOT / "setup.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # not __main__: setup() is not called
    return mod


def test_every_package_folder_is_installed_under_superstat():
    setup = _setup_module()
    folders = {".".join(p.parent.relative_to(ROOT).parts)
               for p in ROOT.glob("superstat/**/__init__.py")}
    folders |= {"superstat." + ".".join(p.parent.relative_to(ROOT).parts)
                for p in ROOT.glob("models/**/__init__.py")}
    assert set(setup.PACKAGES) == folders
    assert setup.PACKAGE_DIR == {"superstat.models": "models"}
    assert all(p == "superstat" or p.startswith("superstat.") for p in setup.PACKAGES)


def test_models_import_under_the_package_name():
    import superstat.models
    from superstat.models import beck_marginal, observations

    assert superstat.models.__name__ == "superstat.models"
    assert observations.__name__ == "superstat.models.observations"
    assert beck_marginal.__module__ == "superstat.models.beck"
