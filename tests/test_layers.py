"""The package's import layers and the absence of import cycles (the contracts in pyproject.toml).

``lint-imports`` (import-linter) reads every import statement of the package, including those
inside functions, and checks the two contracts of ``[tool.importlinter]``: the layers model ->
records -> sim -> design -> {control, estimation, identification} -> plotting -> thesis -> cli, and
no cycle between sibling modules or packages at any depth.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    assert Path(exe).exists(), "import-linter is part of the test extra: pip install -e '.[test]'"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.run([exe, "--no-cache"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    assert "Contracts: 2 kept, 0 broken." in p.stdout
