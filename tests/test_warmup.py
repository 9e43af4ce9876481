"""``softlanding warmup`` and the notice of a cold kernel cache."""

from __future__ import annotations

import importlib
import sys

import pytest
from typer.testing import CliRunner

from softlanding.cli import app

W = importlib.import_module("softlanding.cli.warmup")  # the module (softlanding.cli.warmup is also the command)


def test_cold_cache_is_detected_from_the_integrators_index(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert W.cache_is_cold()
    other = tmp_path / "model_0123"
    other.mkdir()
    (other / "reluctance.gap_denominator-108.py311.nbi").write_bytes(b"")
    assert W.cache_is_cold()  # another module's kernels do not make the simulator warm
    sim = tmp_path / "sim_4567"
    sim.mkdir()
    (sim / "kernel.integrate-12.py311.nbi").write_bytes(b"")
    assert not W.cache_is_cold()


def test_cold_cache_notice_goes_to_a_terminal_only(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    W.cold_cache_notice("simulate")
    assert capsys.readouterr().err == ""  # a log or a pipe: nothing
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    W.cold_cache_notice("actuators")  # lists presets, compiles nothing
    assert capsys.readouterr().err == ""
    W.cold_cache_notice("simulate")
    err = capsys.readouterr().err
    assert "first use" in err and "softlanding warmup" in err and str(tmp_path) in err


def test_warmup_runs_every_group_and_lists_the_times(monkeypatch):
    done = []
    monkeypatch.setattr(
        W, "_steps", lambda: [("first group", lambda: done.append(1)), ("second group", lambda: done.append(2))]
    )
    r = CliRunner().invoke(app, ["warmup", "--quiet"])
    assert r.exit_code == 0, r.output
    assert done == [1, 2] and "first group" in r.output and "2 groups of kernels" in r.output


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_warmup_entry_points_run_through_the_public_api():
    # each step is a small run of the library (a few seconds with the kernels cached): they keep
    # working as the API changes
    steps = W._steps()
    assert len(steps) >= 8
    for _, run in steps:
        run()
