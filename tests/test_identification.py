"""Identification: records, flux estimation, gap fit (2.94)-(2.97), core fit (2.98)-(2.100)."""

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.identification import IdentificationError
from softlanding.identification.core import fit_core
from softlanding.identification.flux import estimate_flux, flux_estimation_error
from softlanding.identification.gap import fit_gap, gap_model
from softlanding.records import Record, RecordError, read_record, write_record
from softlanding.identification.synthetic import generate_core_record, generate_gap_table

VALVE = preset("thesis-table-2.2")


@pytest.fixture(scope="module")
def ja_record():
    # the full Section 2.5.2 protocol (1-9 V, 3 periods each, 100 kHz) with probe noise
    return generate_core_record(VALVE, "ja", seed=0)


def test_record_roundtrip_csv_and_hdf5(tmp_path, ja_record):
    for name in ("r.csv", "r.h5"):
        if name.endswith(".h5"):
            pytest.importorskip("h5py")
        p = write_record(tmp_path / name, ja_record)
        back = read_record(p)
        assert np.allclose(back.current, ja_record.current, rtol=1e-9, atol=1e-12)
        assert back.metadata["periods"] == 3


def test_bad_records(tmp_path, ja_record):
    p = tmp_path / "nounit.csv"
    p.write_text("time,voltage [V],current [A]\n0,1,2\n")
    with pytest.raises(RecordError, match="no unit"):
        read_record(p)
    p.write_text("time [s],voltage [V]\n0,1\n")
    with pytest.raises(RecordError, match="current"):
        read_record(p)
    r = ja_record
    bad = Record(r.time, r.voltage, r.current.copy())
    bad.current[50] = np.nan
    with pytest.raises(RecordError, match="NaN"):
        bad.validate_for_identification()
    clipped = Record(r.time, r.voltage, np.minimum(r.current, 0.8 * r.current.max()))
    with pytest.raises(RecordError, match="clipped"):
        clipped.validate_for_identification()
    with pytest.raises(RecordError, match="clipped"):
        Record(r.time, r.voltage, r.current).validate_for_identification(clip_limits={"current": (-0.1, 0.1)})
    coarse = r.decimate(200)  # 500 Hz
    with pytest.raises(RecordError, match="sampling rate"):
        coarse.validate_for_identification()
    r.validate_for_identification()  # the original passes
    assert r.require_fixed_position() == VALVE.z_min  # from its metadata


def test_flux_estimation_error(ja_record):
    est = estimate_flux(ja_record, N=VALVE.N)
    err = flux_estimation_error(est, ja_record)
    assert abs(err["resistance_relative"]) < 1e-3
    assert abs(err["current_offset_error"]) < 2e-5
    assert err["rms_relative"] < 0.01
    # every amplitude block on its own scale, the 1 V loop included (measured 0.43 %; seeds 0-5 of
    # this record 0.43-1.13 %; the former single drift line over the record gave 0.78 % here)
    assert err["worst_block_rms_relative"] < 0.015
    assert est.reference == "symmetric" and est.correction_kind == "per block"
    with pytest.raises(IdentificationError):
        estimate_flux(Record(ja_record.time, np.ones_like(ja_record.time), ja_record.current))


def test_flux_error_made_in_one_block_stays_there():
    """A voltage edge sampled one sample late in the 9 V block (the old level read at the switching
    instant) shifts the raw integral by 9 V x 10 us for the rest of the record. The correction is
    fitted per amplitude block, so the 1 V block keeps the accuracy of the clean record."""
    from softlanding.identification.synthetic import NO_NOISE

    rec = generate_core_record(VALVE, "fk", seed=0, noise=NO_NOISE)
    clean = flux_estimation_error(estimate_flux(rec, N=VALVE.N), rec)["per_block_rms_relative"]
    t9 = rec.truth["blocks"][-1][0]
    k = int(np.argmin(np.abs(rec.time - (t9 + 0.1 + 0.075))))  # the -9 V -> 0 edge of the second period
    assert rec.voltage[k - 1] == pytest.approx(-9.0) and rec.voltage[k] == pytest.approx(0.0)
    bad = Record(rec.time, rec.voltage.copy(), rec.current, metadata=rec.metadata, truth=rec.truth)
    bad.voltage[k] = -9.0
    est = estimate_flux(bad, N=VALVE.N)
    per = flux_estimation_error(est, bad)["per_block_rms_relative"]
    assert max(per[:4]) < 0.003 and per[0] == pytest.approx(clean[0], abs=5e-4)
    # the jump (9 V x 10 us = 9e-5 Wb) is absorbed in the 9 V block, relative to its own flux
    assert per[4] < 0.01


def test_flux_two_periods_and_unipolar_records():
    """Two periods per amplitude leave no periodicity pair (the first occurrence is skipped): the
    correction is a constant fixed by the loop symmetry. A unipolar record has no symmetry: the
    offset comes from the demagnetized start and the drift per block from periodicity."""
    rec = generate_core_record(VALVE, "fk", seed=3, periods=2, amplitudes=(2.0, 9.0))
    est = estimate_flux(rec, N=VALVE.N)
    assert est.correction_kind == "constant" and est.drift_rate == 0.0
    # the integrated probe noise is left uncorrected within the blocks (measured 1.13 %)
    assert flux_estimation_error(est, rec)["worst_block_rms_relative"] < 0.02
    uni = generate_core_record(VALVE, "fk", seed=3, bipolar=False)
    est = estimate_flux(uni, N=VALVE.N)
    assert est.reference == "start" and est.correction_kind == "per block"
    assert est.correction_values[0] == pytest.approx(0.0, abs=1e-12)
    assert flux_estimation_error(est, uni)["worst_block_rms_relative"] < 0.01
    with pytest.raises(IdentificationError, match="both polarities"):
        estimate_flux(uni, N=VALVE.N, reference="symmetric")


def test_gap_fit_nrmse_below_one_percent():
    table = generate_gap_table()
    fit = fit_gap(table)
    assert fit.nrmse_reluctance < 0.01 and fit.nrmse_derivative < 0.01
    # the fitted closed form's derivative agrees with a finite difference of its value
    z = 4e-4
    R1, _ = gap_model(z * (1 + 1e-6), **fit.parameters)
    R0, _ = gap_model(z * (1 - 1e-6), **fit.parameters)
    _, dR = gap_model(z, **fit.parameters)
    assert (R1 - R0) / (2e-6 * z) == pytest.approx(float(dR), rel=1e-5)


def test_core_fit_ja_recovers_truth(ja_record):
    true = {k: getattr(VALVE, k) for k in ("M_sat", "b", "c", "kappa", "alpha")}
    start = {"M_sat": 1.2e6, "b": 3e-3, "c": 0.6, "kappa": 700.0, "alpha": 3e-3}
    fit = fit_core(ja_record, VALVE, "ja", initial=start, n_starts=1, max_nfev=60)
    assert fit.converged and fit.parameters is not None
    for k, v in true.items():
        # a 95 % interval misses the truth in one record of twenty: with this record kappa sits at
        # 1.96 sigma, inside or just outside ci95 by the last bits of the simulated record (measured
        # on two builds of the same code); 3 sigma is the test's margin
        assert abs(fit.parameters[k] - v) <= 3.0 * fit.std[k], (k, v, fit.parameters[k], fit.std[k])
        rel_std = fit.std[k] / fit.parameters[k]
        if rel_std < 0.02:  # well determined
            assert fit.parameters[k] == pytest.approx(v, rel=0.05)
    floor = fit.errors["noise_floor"]
    assert fit.errors["wNRMSE_flux"] < 1.1 * floor["wNRMSE_flux"]
    assert fit.errors["wNRMSE_current"] < 1.1 * floor["wNRMSE_current"]


def test_core_fit_failures_are_reported(ja_record):
    with pytest.raises(IdentificationError, match="bounds"):
        fit_core(ja_record, VALVE, "ja", bounds={"M_sat": (2e5, 3e5)}, n_starts=1, max_nfev=15)
    with pytest.raises(IdentificationError, match="no parameters reported"):
        fit_core(ja_record, VALVE, "ja", n_starts=1, max_nfev=2)
    res = fit_core(ja_record, VALVE, "ja", n_starts=1, max_nfev=2, strict=False)
    assert res.parameters is None and not res.converged and res.as_dict()["parameters"] is None


def test_core_fit_start_where_the_model_cannot_run_is_not_a_minimum(ja_record):
    """RAM-GP started with α_mf χ_e > 0.95 (the mean-field feedback makes dM/dH infinite): every
    residual is the failure stand-in, the optimizer stops on the flat value, and the fit must say
    it found no minimum instead of reporting the start as fitted."""
    start = {"M_s": 5e5, "H_c": 200.0, "sigma": 450.0, "M_rev": 7e5, "H_rev": 1300.0, "alpha": 1.9e-3}
    res = fit_core(ja_record, VALVE, "gp", initial=start, n_starts=1, max_nfev=10, strict=False)
    assert not res.converged and res.parameters is None
    assert "could not be simulated" in res.starts[0]["message"]
    with pytest.raises(IdentificationError, match="no parameters reported"):
        fit_core(ja_record, VALVE, "gp", initial=start, n_starts=1, max_nfev=10)


def test_noise_free_protocol_record_is_not_taken_as_clipped():
    """`identify core` refused a noise-free Section 2.5.2 record: its highest pulse "stuck at its extreme
    value 24 V"; `identify flux` flagged a noiseless 0 V stretch. A plateau at the extreme while the
    current still changes is the applied signal, and a channel resting at 0 is not clipped."""
    from softlanding.identification.synthetic import NO_NOISE

    r = generate_core_record(VALVE, "ja", noise=NO_NOISE, seed=0)
    r.validate_for_identification()
    rest = Record(
        np.arange(400) * 1e-5,
        np.r_[np.full(100, 5.0), np.zeros(300)],
        np.r_[np.full(100, 0.5), 0.5 * np.exp(-np.arange(300) / 20.0)],
    )
    rest.check_acquisition("identification")
    # the same plateaus with the current frozen are clipping
    frozen = Record(r.time, np.minimum(r.voltage, 0.8 * r.voltage.max()), r.current.copy())
    k = np.flatnonzero(frozen.voltage == frozen.voltage.max())
    frozen.current[k] = frozen.current[k[0]]
    with pytest.raises(RecordError, match="column 'voltage' is stuck at its extreme value"):
        frozen.validate_for_identification()


def test_gap_fit_on_the_edge_of_its_domain_is_not_converged():
    """A table (2.30) cannot follow used to end with R_g0 ~ 0, "converged": true and no standard
    deviations. Here R_g = c z (no gap at z = 0): R_g0 and k1 are driven to 0."""
    from softlanding.identification.gap import fit_gap
    from softlanding.identification.synthetic import GapTable

    z = np.linspace(0.05e-3, 0.9e-3, 18)
    fit = fit_gap(GapTable(z, 1e11 * z, np.full(z.size, 1e11), {}))
    assert not fit.converged
    assert "R_g0" in fit.at_bounds and "edge of their domain" in fit.message
    d = fit.as_dict()
    assert d["converged"] is False and "R_g0" in d["at_bounds"]
    good = fit_gap(generate_gap_table())
    assert good.converged and good.at_bounds == []
