"""What an installed package must carry besides its modules, and the one source of its version.

``.ci/package-check`` runs this file against the wheel installed into a fresh virtual environment
outside the source tree (``SOFTLANDING_INSTALLED=1``), which catches package data missing from the
sdist or the wheel: the presets (TOML), the generated code, the report template, ``py.typed``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

import softlanding
from softlanding.cli import app

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(softlanding.__file__).resolve().parent
INSTALLED = os.environ.get("SOFTLANDING_INSTALLED") == "1"


def test_the_package_under_test_is_the_installed_one_when_asked():
    if not INSTALLED:
        pytest.skip("run by .ci/package-check against the installed wheel")
    assert "site-packages" in PACKAGE.parts, f"softlanding imported from {PACKAGE}, not from the installed wheel"


def test_presets_generated_code_and_typing_marker_are_shipped():
    from softlanding.model import list_presets, preset

    names = [name for name, _ in list_presets()]
    assert {"thesis-table-2.2", "thesis-table-3.1", "thesis-table-6.1", "thesis-table-B.1"} <= set(names)
    for name in names:
        assert preset(name).name == name
    for module in ("softlanding.design._optimal_generated", "softlanding.estimation._model_generated"):
        importlib.import_module(module)
    assert (PACKAGE / "py.typed").is_file()
    assert (PACKAGE / "thesis" / "templates" / "report.html").is_file()  # the reproduction report's template


def test_version_has_one_source():
    # the installed metadata is read from softlanding.__version__ (pyproject.toml: dynamic version)
    assert importlib.metadata.version("softlanding") == softlanding.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", softlanding.__version__)
    r = CliRunner().invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"softlanding {softlanding.__version__}"
    if not INSTALLED:  # the source tree: no second copy of the number
        pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
        project = pyproject.split("\n[project]\n", 1)[1].split("\n[", 1)[0]  # the [project] table
        assert re.search(r'^dynamic = \["version"\]', project, flags=re.M)
        assert not re.search(r"^version = ", project, flags=re.M)
        assert 'version = { attr = "softlanding.__version__" }' in pyproject
        cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
        assert re.search(rf"^version: {re.escape(softlanding.__version__)}$", cff, flags=re.M), (
            "CITATION.cff names another version than softlanding.__version__"
        )
