"""Local observability of the decision vector through the input function, (4.52)-(4.53): the ranks
and singular values against numpy's own rank and an eigen-decomposition of GᵀG, bad input, and the
command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.control.reduction import observability, sensitivities
from softlanding.errors import ParameterError
from softlanding.thesis.chapter4 import nominal_parametrization


@pytest.fixture(scope="module")
def making():
    return nominal_parametrization("making")


def test_ranks_and_effects_match_a_second_algorithm(making):
    o = observability(making, 1e-3)
    G, t = sensitivities(making)
    n, d = G.shape
    # second algorithm: the eigenvalues of GᵀG are the squared singular values
    ev = np.sort(np.linalg.eigvalsh(G.T @ G))[::-1]
    assert np.allclose(np.array(o.rms_effects) ** 2 * n, ev, rtol=1e-6, atol=1e-12 * ev[0])
    assert o.rank == np.linalg.matrix_rank(G, tol=1e-9 * np.sqrt(ev[0])) == d
    k0 = int(np.searchsorted(t, o.consecutive_start))
    assert o.consecutive_rank == np.linalg.matrix_rank(G[k0 : k0 + d], tol=1e-9 * o.consecutive_singular_values[0])
    # unit right singular vectors, and the effective rank counts the effects above χ_tol
    assert np.allclose(np.linalg.norm(o.directions, axis=1), 1.0)
    assert o.effective_rank == sum(x > 1e-3 for x in o.rms_effects) and 0 < o.effective_rank < d
    # a looser χ_tol counts fewer directions
    assert observability(making, 1e-2).effective_rank < o.effective_rank


def test_bad_input_is_refused(making):
    with pytest.raises(ParameterError, match="tol"):
        observability(making, 0.0)
    with pytest.raises(ParameterError, match="rank_rtol"):
        observability(making, 1e-3, rank_rtol=2.0)


def test_command(tmp_path):
    r = CliRunner().invoke(app, ["r2r", "observability", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert set(out) == {"making", "breaking"} and out["making"]["rank"] == len(out["making"]["names"])
    r = CliRunner().invoke(app, ["r2r", "observability", "--tol", "-1"])
    assert r.exit_code == 2 and "--tol" in r.output
