"""The estimator model built from the model package, and the core fit (6.40) on a record alone.

Independent references: the Table 2.1(a) map typed here, the force of (6.3) written out, and
synthetic records whose voltage is constructed so that the flux-linkage balance (6.13) holds
exactly for a known λ(t) and known core constants (the fit must return them).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from softlanding.errors import ParameterError
from softlanding.estimation import (
    EstimatorModel,
    estimator_model_for_record,
    fit_core_to_record,
)
from softlanding.estimation.fit import record_flux_linkage
from softlanding.model import preset
from softlanding.records import Record, write_record

TS = 20e-6


def test_from_actuator_uses_table_2_1a():
    a = preset("thesis-table-3.1")
    m = EstimatorModel.from_actuator(a)
    n2 = a.N * a.N
    assert (m.R_g0, m.dR_g0, m.k1, m.k2) == (a.R_g0 / n2, a.dR_g0 / n2, a.k1, a.k2)
    assert (m.R_c0, m.lambda_sat) == (a.R_c0 / n2, a.N * a.phi_sat)
    lz = a.z_max - a.z_min
    assert (m.m_mov, m.k_sp, m.c_f) == (a.m_mov * lz**2, a.k_sp * lz**2, a.c_f * lz**2)
    # a RAM-JA-only actuator needs the fitted constants
    with pytest.raises(ParameterError, match="fit_core_to_record"):
        EstimatorModel.from_actuator(preset("thesis-table-6.1"))


def test_force_and_core_term_of_6_2_6_3():
    m = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.75, lambda_sat=0.0238)
    zs = np.linspace(0.0, 1.0, 11)
    vs = np.linspace(-300.0, 300.0, 11)
    lam = np.linspace(0.0, 0.02, 11)
    f = m.k_sp * (m.z_sp - zs) - m.c_f * vs - 0.5 * m.gap_reluctance_d1(zs) * lam**2
    assert m.force(zs, vs, lam) == pytest.approx(f, rel=1e-14, abs=1e-18)
    assert m.acceleration(zs, vs, lam, 2e-6) == pytest.approx((f + 2e-6) / m.m_mov, rel=1e-14)
    assert m.core_reluctance(np.array([0.01, -0.01])) == pytest.approx(1.75 / (1 - 0.01 / 0.0238), rel=1e-15)
    # at and beyond λ_sat there is no core reluctance: +inf, not a negative number
    assert np.all(np.isinf(m.core_reluctance(np.array([0.0238, 0.03]))))


def test_gap_denominator_check_names_the_fix():
    a = preset("thesis-table-6.1")
    m = EstimatorModel.from_actuator(a, R_c0=1.75, lambda_sat=0.0238)
    with pytest.raises(ParameterError, match="k1"):
        m.with_overrides(k1=-1e4, k2=1e-3)


def _synthetic_record(model, with_position: bool):
    """λ(t) rising on z_max, a motion down, held and falling on z_min; the current is h#(z#, λ)
    (6.2) of ``model`` and the voltage makes (6.13) exact: v_k = (λ_k − λ_{k−1})/T_s + R ι_{k−1}."""
    n = 1200
    t = np.arange(n) * TS
    zs = np.ones(n)
    zs[400:600] = 1.0 - 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, 200)))
    zs[600:] = 0.0
    contact = np.where(zs == 1.0, 3, np.where(zs == 0.0, 1, 2))
    lam = 0.9 * model.lambda_sat * np.sin(np.linspace(0.0, np.pi, n)) ** 2
    cur = model.current(zs, lam)
    v = np.zeros(n)
    v[1:] = np.diff(lam) / TS + model.R * cur[:-1]
    pos = model.z_min + model.travel * zs if with_position else None
    return Record(time=t, voltage=v, current=cur, contact=contact, position=pos), lam


@pytest.mark.parametrize("with_position", [False, True])
def test_core_fit_from_a_record_recovers_the_constants(with_position):
    truth = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.6, lambda_sat=0.025)
    rec, lam = _synthetic_record(truth, with_position)
    assert record_flux_linkage(rec, truth.R) == pytest.approx(lam, abs=1e-15)
    fit = fit_core_to_record(truth.with_overrides(R_c0=0.3, lambda_sat=1.0), rec)
    assert fit.n_samples == (rec.n_samples if with_position else int(np.count_nonzero(rec.contact != 2)))
    assert fit.R_c0 == pytest.approx(1.6, rel=1e-7)
    assert fit.lambda_sat == pytest.approx(0.025, rel=1e-7)
    model, fit2 = estimator_model_for_record(preset("thesis-table-6.1"), rec)
    assert (model.R_c0, model.lambda_sat) == (fit2.R_c0, fit2.lambda_sat)
    assert fit2.R_c0 == pytest.approx(1.6, rel=1e-7)


def test_core_fit_needs_known_positions():
    truth = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.6, lambda_sat=0.025)
    rec, _ = _synthetic_record(truth, False)
    moving = Record(
        time=rec.time, voltage=rec.voltage, current=rec.current, contact=np.r_[3, np.full(rec.n_samples - 1, 2)]
    )
    with pytest.raises(ParameterError, match="at rest"):
        fit_core_to_record(truth, moving)


def test_estimate_run_needs_no_thesis_code(tmp_path):
    """``softlanding estimate run`` on a RAM-JA actuator: the core fit and the estimator alone."""
    truth = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.6, lambda_sat=0.025)
    rec, _ = _synthetic_record(truth, False)
    f = tmp_path / "rec.csv"
    write_record(f, rec)
    code = (
        "import json, sys\nfrom typer.testing import CliRunner\nfrom softlanding.cli import app\n"
        f"r = CliRunner().invoke(app, ['estimate', 'run', '--data', {str(f)!r}, '--no-plot', '--json'])\n"
        "assert r.exit_code == 0, r.output\n"
        "print(json.dumps({'summary': json.loads(r.output), "
        "'thesis': sorted(m for m in sys.modules if m.startswith('softlanding.thesis'))}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["thesis"] == []
    assert d["summary"]["core_constants"]["R_c0"] == pytest.approx(1.6, rel=1e-6)
    assert "rest samples" in d["summary"]["core_constants"]["source"]
