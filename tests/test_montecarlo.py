"""Monte Carlo engine: seeded draws (3.64)-(3.67), reproducibility across executors, store, resume."""

import math
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.errors import ParameterError, SimulationError
from softlanding.sim import simulate
from softlanding.sim.simulate import default_atol
from softlanding.sim import montecarlo as mc

SLOW_TASK = textwrap.dedent("""
    import time
    import numpy as np

    def slow_task(indices, rng_seeds, delay=0.0):
        time.sleep(delay)
        x = np.array([np.random.default_rng(s).standard_normal() for s in rng_seeds])
        return {"x": x, "index": indices.copy(), "square": np.stack([x, x * x], axis=1)}

    def bad_shape_task(indices, rng_seeds):
        return {"x": np.zeros(len(indices) + 1)}

    def failing_task(indices, rng_seeds):
        if indices[0] >= 4:
            raise RuntimeError("boom")
        return {"x": np.zeros(len(indices))}
""")


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1")


@pytest.fixture(scope="module")
def square_params(valve):
    """Uncontrolled 50 V / 0 V commutations under 1 % perturbations and σ_T = 5 °C."""
    making = mc.Commutation.from_signal("making", 50.0, 8e-3)
    breaking = mc.Commutation.from_signal("breaking", 0.0, 8e-3, hold=50.0)
    return dict(actuator=valve, commutations=(making, breaking), input="voltage", sigma_temperature=5.0)


@pytest.fixture()
def toy_module(tmp_path, monkeypatch):
    (tmp_path / "mc_toy_tasks.py").write_text(SLOW_TASK)
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    import mc_toy_tasks

    importlib.reload(mc_toy_tasks)
    return mc_toy_tasks


def _same(a, b):
    assert set(a.keys()) == set(b.keys())
    for k in a.keys():
        x, y = a[k], b[k]
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


# ------------------------------------------------------------------------------------ seeds
def test_run_seeds_are_spawned_children():
    kids = np.random.SeedSequence(11).spawn(7)
    words = mc.run_seeds(11, range(7))
    for k in range(7):
        assert np.array_equal(words[k], kids[k].generate_state(4))
    assert np.array_equal(mc.run_seeds(11, [5, 2]), words[[5, 2]])
    assert not np.array_equal(mc.run_seeds(12, [0]), words[[0]])


def test_chunk_ranges():
    assert mc.chunk_ranges(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert mc.chunk_ranges(3, 10) == [(0, 3)]


# ----------------------------------------------------------------------------- draws (3.64)
def test_draw_statistics_follow_3_65_to_3_67(valve):
    n = 20_000
    P = mc.draw_parameters(valve, mc.run_seeds(3, range(n)), sigma_p=0.01, sigma_temperature=10.0)
    from softlanding.sim import layout as K

    stroke = valve.z_max - valve.z_min
    # (3.65): absolute spread (z_max − z_min)·σ_p for both stops
    for j, nom in ((K.P_ZMIN, valve.z_min), (K.P_ZMAX, valve.z_max)):
        assert abs(P[:, j].mean() - nom) < 4 * 0.01 * stroke / math.sqrt(n)
        assert P[:, j].std() == pytest.approx(0.01 * stroke, rel=0.03)
    # (3.66): relative spread σ_p
    for name, j in (
        ("k_sp", K.P_KSP),
        ("z_sp", K.P_ZSP),
        ("c_f", K.P_CF),
        ("N", K.P_N),
        ("R_c0", K.P_RC0),
        ("phi_sat", K.P_PHISAT),
        ("k_eddy", K.P_KEDDY),
        ("m_mov", K.P_M),
    ):
        nom = getattr(valve, name)
        assert P[:, j].std() / nom == pytest.approx(0.01, rel=0.03), name
        assert abs(P[:, j].mean() / nom - 1) < 4 * 0.01 / math.sqrt(n), name
    # (3.67): R_nom α_R σ_T = 50 Ω · 0.004/K · 10 K = 2 Ω
    assert P[:, K.P_R].std() == pytest.approx(valve.R * 0.004 * 10.0, rel=0.03)
    # parameters outside (3.64) stay nominal
    for j, nom in ((K.P_RG0, valve.R_g0), (K.P_DRG0, valve.dR_g0), (K.P_K1, valve.k1), (K.P_K2, valve.k2)):
        assert np.all(P[:, j] == nom)
    # independent deviates: sample correlations are small
    cols = [K.P_ZMIN, K.P_ZMAX, K.P_KSP, K.P_ZSP, K.P_CF, K.P_N, K.P_RC0, K.P_PHISAT, K.P_KEDDY, K.P_M, K.P_R]
    c = np.corrcoef(P[:, cols].T)
    assert np.max(np.abs(c - np.eye(len(cols)))) < 5 / math.sqrt(n)


def test_draws_depend_only_on_run_index(valve):
    seeds = mc.run_seeds(9, range(50))
    full = mc.draw_parameters(valve, seeds, sigma_temperature=5.0)
    part = mc.draw_parameters(valve, mc.run_seeds(9, [17, 3]), sigma_temperature=5.0)
    assert np.array_equal(part, full[[17, 3]])
    # σ_T only changes R: the other parameters of the same run are the same draws
    cold = mc.draw_parameters(valve, seeds, sigma_temperature=0.0)
    from softlanding.sim import layout as K

    assert np.all(cold[:, K.P_R] == valve.R)
    other = [j for j in range(K.N_PARAMS) if j != K.P_R]
    assert np.array_equal(cold[:, other], full[:, other])


def test_draws_are_those_of_version_0_1():
    """Rows of draw_parameters computed once with the code before the perturbation model was shared
    (the pre-move checkout, softlanding.studies.montecarlo) and pinned: existing stores and the
    reproduction report depend on the draws staying the same bit for bit."""
    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    old = [
        [
            0.00162478057647746,
            61.61479204988349,
            0.019150936602147645,
            0.8017051139339805,
            0.0,
            0.00039145865754098983,
            0.0014084289306234446,
            0.0,
            49.41588707843388,
            1201.0850070231277,
            1629.6947340201928,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            4491274.000170671,
            2.6291375055559136e-05,
        ]
        + [0.0] * 7,
        [
            0.0016150197494759738,
            62.09466316914586,
            0.019427298063126562,
            0.797278950530359,
            0.0,
            0.00039348656528851,
            0.0014186485033220602,
            0.0,
            47.65123315618678,
            1189.8543915235468,
            1649.0236397599333,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            4409236.123869528,
            2.6131859411870652e-05,
        ]
        + [0.0] * 7,
        [
            0.0016242746885102757,
            62.35912368931834,
            0.019141216041633966,
            0.7959015464837416,
            0.0,
            0.0003978492879339587,
            0.0013916498274626453,
            0.0,
            47.497014678059884,
            1191.5712874341543,
            1618.190113027135,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            4376626.228083813,
            2.682147602638965e-05,
        ]
        + [0.0] * 7,
    ]
    P = mc.draw_parameters(valve, mc.run_seeds(3, [0, 1, 7]), sigma_p=0.01, sigma_temperature=10.0)
    # 0.1's packed vector had 24 entries; 0.3 appended gamma_yield_speed (0: constant γ, as before)
    assert P[:, :24].tolist() == old and not P[:, 24:].any()
    ja_old = [
        0.001595999480097595,
        61.83405881232644,
        0.019028432626987613,
        0.8007158980579062,
        0.0,
        0.0003974815409193222,
        0.0013965203399977774,
        0.0,
        47.872979205336975,
        1196.01700895179,
        1651.835515192414,
        5594000.0,
        110500000000.0,
        1318.0,
        0.009735,
        0.0,
        0.0,
        1450000.0,
        0.00245,
        0.736,
        942.0,
        0.00366,
        0.055,
        1.26e-05,
    ]
    ja = mc.draw_parameters(preset("thesis-table-6.1"), mc.run_seeds(5, [2]), model="ja", sigma_temperature=5.0)
    assert ja[0, :24].tolist() == ja_old and not ja[0, 24:].any()


@pytest.mark.parametrize(
    "kw, word",
    [
        ({"sigma_p": -0.01}, "sigma_p"),
        ({"sigma_p": 0.5}, "sigma_p"),
        ({"sigma_p": float("nan")}, "sigma_p"),
        ({"sigma_temperature": -1.0}, "sigma_temperature"),
        ({"sigma_temperature": 100.0}, "sigma_temperature"),
        ({"alpha_R": -0.004}, "alpha_R"),
    ],
)
def test_draw_rejects_bad_spreads(valve, kw, word):
    with pytest.raises(ParameterError, match=word):
        mc.draw_parameters(valve, mc.run_seeds(0, range(3)), **kw)


def test_draw_rejects_unphysical_draws(valve):
    # (3.65) with σ_p = 0.19: z_min spreads by 0.19·1.2 mm = 0.23 mm and turns negative in some draws
    with pytest.raises(ParameterError, match="not physical"):
        mc.draw_parameters(valve, mc.run_seeds(0, range(2000)), sigma_p=0.19)
    with pytest.raises(ParameterError, match="rng_seeds"):
        mc.draw_parameters(valve, np.zeros((3, 2), dtype=np.uint32))


# -------------------------------------------------------------------- commutation task (3.68)
def test_commutation_task_matches_single_simulations(valve, square_params):
    idx = np.arange(4)
    out = mc.commutation_task(idx, mc.run_seeds(5, idx), **square_params)
    names = ["m_mov", "R", "z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0", "phi_sat", "k_eddy"]
    for k in idx:
        unit = valve.with_overrides(**{nm: float(out[f"param_{nm}"][k]) for nm in names})
        for op, sig in (("making", 50.0), ("breaking", 0.0)):
            # the task uses the nominal unit's absolute tolerances for every run
            r = simulate(
                unit,
                sig,
                operation=op,
                hold_voltage=50.0,
                t_end=8e-3,
                diode=True,
                rtol=1e-7,
                atol=default_atol(valve, 1e-7),
            )
            v = np.array([c.velocity for c in r.contacts])
            n = out[f"{op}_n_contacts"][k]
            assert n == len(v) >= 1
            np.testing.assert_allclose(out[f"{op}_contact_velocity"][k, :n], v, rtol=1e-9, atol=1e-12)
            # (3.68): sqrt(m/m_nom Σ v²)
            veq = math.sqrt(unit.m_mov / valve.m_mov * float(np.sum(v * v)))
            assert out[f"{op}_equivalent_velocity"][k] == pytest.approx(veq, rel=1e-9)
            assert out[f"{op}_landed"][k]
            target = unit.z_min if op == "making" else unit.z_max
            assert out[f"{op}_final_position"][k] == target
    assert np.all(out["making_status"] == 0) and np.all(out["breaking_status"] == 0)


def test_current_input_ignores_resistance(valve):
    """Under an ideal current source the trajectory does not depend on R (Section 3.5.2)."""
    mk = mc.Commutation.from_signal("making", 1.0, 8e-3)
    br = mc.Commutation.from_signal("breaking", 0.0, 8e-3, hold=1.0)
    idx = np.arange(16)
    seeds = mc.run_seeds(2, idx)
    a = mc.commutation_task(idx, seeds, actuator=valve, commutations=(mk, br), input="current", sigma_temperature=0.0)
    b = mc.commutation_task(idx, seeds, actuator=valve, commutations=(mk, br), input="current", sigma_temperature=10.0)
    assert not np.array_equal(a["param_R"], b["param_R"])
    for op in ("making", "breaking"):
        np.testing.assert_array_equal(a[f"{op}_equivalent_velocity"], b[f"{op}_equivalent_velocity"])


# ------------------------------------------------------------------ executors give identical bits
def test_same_bits_inline_processes_chunks_threads(square_params):
    ref = mc.run_study(mc.commutation_task, 600, 21, chunk_size=200, params=square_params, progress=False)
    assert ref.executor == "inline" and ref.complete and ref["making_status"].shape == (600,)
    other_chunks = mc.run_study(mc.commutation_task, 600, 21, chunk_size=77, params=square_params, progress=False)
    import numba

    before = numba.get_num_threads()
    one_thread = mc.run_study(
        mc.commutation_task, 600, 21, chunk_size=200, params=square_params, progress=False, numba_threads=1
    )
    assert numba.get_num_threads() == before  # the caller's thread count is restored
    procs = mc.run_study(
        mc.commutation_task,
        600,
        21,
        chunk_size=200,
        params=square_params,
        progress=False,
        local="processes",
        local_workers=2,
    )
    assert procs.executor == "processes"
    # a pool of one process is not started (it would only add its start-up): the chunks run here,
    # with the one numba thread a worker would have, and give the same bits
    one_process = mc.run_study(
        mc.commutation_task,
        600,
        21,
        chunk_size=200,
        params=square_params,
        progress=False,
        local="processes",
        local_workers=1,
    )
    assert one_process.executor == "inline" and numba.get_num_threads() == before
    one_chunk = mc.run_study(
        mc.commutation_task, 600, 21, chunk_size=600, params=square_params, progress=False, local="processes"
    )
    assert one_chunk.executor == "inline"
    for r in (other_chunks, one_thread, procs, one_process, one_chunk):
        _same(ref, r)
    # another seed gives other draws
    other = mc.run_study(mc.commutation_task, 50, 22, chunk_size=50, params=square_params, progress=False)
    assert not np.array_equal(other["param_m_mov"], ref["param_m_mov"][:50])


def test_local_cluster_two_workers_identical(square_params, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref = mc.run_study(mc.commutation_task, 500, 4, chunk_size=100, params=square_params, progress=False)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        viaclient = mc.run_study(
            mc.commutation_task,
            500,
            4,
            chunk_size=100,
            params=square_params,
            progress=False,
            client=client,
            store=tmp_path / "dask.sqlite",
        )
        assert viaclient.executor == "dask"
        _same(ref, viaclient)
        # the address form used by --scheduler
        viaaddr = mc.run_study(
            mc.commutation_task,
            200,
            4,
            chunk_size=100,
            params=square_params,
            progress=False,
            scheduler=cluster.scheduler_address,
        )
        _same(
            viaaddr, type(ref)(arrays={k: v[:200] for k, v in ref.arrays.items()}, n_runs=200, seed=4, chunk_size=100)
        )
    _same(ref, mc.load_study(tmp_path / "dask.sqlite"))


def test_workers_option_starts_a_local_cluster(square_params):
    pytest.importorskip("distributed")
    ref = mc.run_study(mc.commutation_task, 120, 8, chunk_size=40, params=square_params, progress=False)
    r = mc.run_study(mc.commutation_task, 120, 8, chunk_size=40, params=square_params, progress=False, workers=2)
    assert r.executor == "dask"
    _same(ref, r)


# --------------------------------------------------------------------------- store and resume
def test_store_roundtrip_and_reuse(toy_module, tmp_path):
    path = tmp_path / "toy.sqlite"
    r1 = mc.run_study(toy_module.slow_task, 25, 1, chunk_size=10, store=path, progress=False)
    assert r1.chunks_computed == 3 and r1.chunks_loaded == 0
    back = mc.load_study(path)
    _same(r1, back)
    assert back.n_runs == 25 and back.seed == 1 and back.complete
    np.testing.assert_array_equal(back["index"], np.arange(25))
    # the same study again: everything comes from the store
    r2 = mc.run_study(toy_module.slow_task, 25, 1, chunk_size=10, store=path, progress=False)
    assert r2.chunks_computed == 0 and r2.chunks_loaded == 3 and r2.executor == "store"
    _same(r1, r2)
    # a longer study reuses the full chunks of the shorter one (runs depend only on their index)
    r3 = mc.run_study(toy_module.slow_task, 45, 1, chunk_size=10, store=path, progress=False)
    assert r3.chunks_loaded == 2 and r3.chunks_computed == 3
    _same(mc.run_study(toy_module.slow_task, 45, 1, chunk_size=10, progress=False), r3)
    # another seed (another study) is refused instead of being mixed in
    with pytest.raises(ParameterError, match="another study"):
        mc.run_study(toy_module.slow_task, 25, 2, chunk_size=10, store=path, progress=False)
    with pytest.raises(ParameterError, match="another study"):
        mc.run_study(toy_module.slow_task, 25, 1, chunk_size=10, store=path, progress=False, params={"delay": 0.001})


def test_resume_after_kill(toy_module, tmp_path):
    """Kill a study part-way (SIGKILL), rerun it: finished chunks are kept, the result is identical."""
    path = tmp_path / "killed.sqlite"
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r}); import mc_toy_tasks as t; "
        "from softlanding.sim.montecarlo import run_study; "
        f"run_study(t.slow_task, 40, 5, chunk_size=4, params={{'delay': 0.25}}, store={str(path)!r}, progress=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        done = 0
        # no deadline: a cold start of the child (imports, compile cache) may take a minute
        while proc.poll() is None:
            if path.exists():
                try:
                    with sqlite3.connect(str(path), timeout=5) as db:
                        done = db.execute("SELECT COUNT(*) FROM chunks").fetchone()[0]
                except sqlite3.OperationalError:
                    done = 0
                if done >= 3:
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the study finished before it could be interrupted"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=600)  # a hang guard, not a performance bound
    partial = mc.load_study(path, allow_partial=True)
    assert not partial.complete and 3 <= partial.chunks_loaded < 10
    with pytest.raises(ParameterError, match="incomplete"):
        mc.load_study(path)
    resumed = mc.run_study(
        toy_module.slow_task, 40, 5, chunk_size=4, params={"delay": 0.25}, store=path, progress=False
    )
    assert resumed.chunks_loaded == partial.chunks_loaded
    assert resumed.chunks_computed == 10 - partial.chunks_loaded
    fresh = mc.run_study(toy_module.slow_task, 40, 5, chunk_size=4, params={"delay": 0.0}, progress=False)
    _same(fresh, resumed)
    _same(fresh, mc.load_study(path))


def test_failure_keeps_finished_chunks(toy_module, tmp_path):
    path = tmp_path / "fail.sqlite"
    with pytest.raises(SimulationError, match=r"failing_task failed on runs 4-5.*boom"):
        mc.run_study(toy_module.failing_task, 10, 0, chunk_size=2, store=path, progress=False)
    part = mc.load_study(path, allow_partial=True)
    assert part.chunks_loaded == 2 and part["x"].shape == (4,)


def test_progress_is_reported_to_a_callback_and_the_library_prints_nothing(toy_module, tmp_path, capsys):
    calls = []
    mc.run_study(toy_module.slow_task, 6, 0, chunk_size=2, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(0, 6), (2, 6), (4, 6), (6, 6)]
    mc.run_study(toy_module.slow_task, 6, 0, chunk_size=2, progress=True)  # accepted, reports nothing
    assert capsys.readouterr() == ("", "")
    # a resumed study reports the runs read from its store first
    path = tmp_path / "resume.sqlite"
    with pytest.raises(SimulationError):
        mc.run_study(toy_module.failing_task, 10, 0, chunk_size=2, store=path, progress=False)
    calls.clear()
    mc.run_study(
        toy_module.failing_task,
        4,
        0,
        chunk_size=2,
        store=path,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert calls == [(4, 4)]
    with pytest.raises(ParameterError, match="progress"):
        mc.run_study(toy_module.slow_task, 2, 0, progress="yes")


def test_cli_progress_bar_shows_count_rate_and_remaining_time(monkeypatch, capsys):
    from softlanding.cli import progress as cli_progress

    with cli_progress.progress_bar("runs", quiet=True) as bar:
        assert bar is None
    monkeypatch.setattr(cli_progress, "_stderr_is_terminal", lambda: False)
    with cli_progress.progress_bar("runs") as bar:
        assert bar is None  # stderr is not a terminal: quiet
    monkeypatch.setattr(cli_progress, "_stderr_is_terminal", lambda: True)
    with cli_progress.progress_bar("open-loop runs") as bar:
        for done in (0, 2, 4, 6):
            bar(done, 6)
    err = capsys.readouterr().err
    assert "open-loop runs" in err and "6/6" in err and "runs/s" in err and "left" in err


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kw, word",
    [
        ({"n_runs": 0}, "n_runs"),
        ({"n_runs": -3}, "n_runs"),
        ({"n_runs": 2.5}, "n_runs"),
        ({"n_runs": True}, "n_runs"),
        ({"seed": -1}, "seed"),
        ({"seed": "x"}, "seed"),
        ({"seed": 1.0}, "seed"),
        ({"chunk_size": 0}, "chunk_size"),
        ({"workers": 0}, "workers"),
        ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "either"),
        ({"local": "threads"}, "local"),
        ({"numba_threads": 0}, "numba_threads"),
        ({"local_workers": 0}, "local_workers"),
    ],
)
def test_run_study_rejects_bad_arguments(toy_module, kw, word):
    args = {"n_runs": 4, "seed": 0, "chunk_size": 2, "progress": False}
    args.update(kw)
    n_runs, seed = args.pop("n_runs"), args.pop("seed")
    with pytest.raises(ParameterError, match=word):
        mc.run_study(toy_module.slow_task, n_runs, seed, **args)


def test_run_study_rejects_bad_tasks(toy_module, tmp_path):
    with pytest.raises(ParameterError, match="top-level"):
        mc.run_study(lambda i, s: {"x": i}, 4, 0, progress=False)
    with pytest.raises(ParameterError, match="callable"):
        mc.run_study(42, 4, 0, progress=False)
    with pytest.raises(SimulationError, match="first axis"):
        mc.run_study(toy_module.bad_shape_task, 4, 0, chunk_size=2, progress=False)
    with pytest.raises(ParameterError, match="directory"):
        mc.run_study(toy_module.slow_task, 4, 0, store=tmp_path, progress=False)
    with pytest.raises(ParameterError, match="does not exist"):
        mc.run_study(toy_module.slow_task, 4, 0, store=tmp_path / "no" / "such.sqlite", progress=False)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(ParameterError, match="not a study file"):
        mc.run_study(toy_module.slow_task, 4, 0, store=junk, progress=False)
    with pytest.raises(ParameterError, match="no such study file"):
        mc.load_study(tmp_path / "missing.sqlite")


def test_unreachable_scheduler_is_a_clear_error(toy_module):
    pytest.importorskip("distributed")
    with pytest.raises(ParameterError, match="could not connect"):
        mc.run_study(toy_module.slow_task, 4, 0, scheduler="tcp://127.0.0.1:9", progress=False)


# ------------------------------------------------------------------------------ signal knots
from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 400), seed=st.integers(0, 2**32 - 1), tol=st.floats(1e-6, 1.0))
def test_compress_signal_stays_within_tolerance(n, seed, tol):
    from softlanding.sim.signals import LINEAR, Signal

    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-7, 1e-5, n))
    v = np.cumsum(rng.normal(0, 0.3, n)) + np.where(rng.random(n) < 0.05, 5.0, 0.0)
    sig = Signal(t, v, LINEAR, "voltage")
    small = mc.compress_signal(sig, tol)
    assert small.times[0] == t[0] and small.times[-1] == t[-1]
    assert np.all(np.isin(small.times, t)) and small.times.size <= n
    probe = np.concatenate([t, 0.5 * (t[1:] + t[:-1]), rng.uniform(t[0], t[-1], 200)])
    dev = np.abs(np.interp(probe, small.times, small.values) - np.interp(probe, t, v))
    assert dev.max() <= tol * (1 + 1e-9) + 1e-12


def test_compress_signal_special_cases():
    from softlanding.sim.signals import LINEAR, PREVIOUS, Signal

    t = np.linspace(0, 1e-3, 101)
    line = Signal(t, 3.0 * t, LINEAR, "voltage")
    assert mc.compress_signal(line, 1e-9).times.size == 2  # a straight line needs its two ends
    assert mc.compress_signal(line, 0.0) is line
    zoh = Signal(t, np.sin(t * 1e4), PREVIOUS, "voltage")
    assert mc.compress_signal(zoh, 0.1) is zoh  # zero-order hold: every step is a knot
    with pytest.raises(ParameterError, match="tolerance"):
        mc.compress_signal(line, -1.0)
    with pytest.raises(ParameterError, match="tolerance"):
        mc.compress_signal(line, float("nan"))


def test_fingerprints_survive_the_module_move():
    """Stores written before the library/thesis move keep their identity: these fingerprints were
    computed by version 0.1 (tasks in ``softlanding.studies``), before the move, and are pinned here."""
    from softlanding.model import preset
    from softlanding.sim.montecarlo import commutation_task, study_fingerprint
    from softlanding.thesis.chapter4 import r2r_task

    a = preset("thesis-table-3.1")
    assert (
        study_fingerprint(commutation_task, 7, 100, {"actuator": a, "sigma_p": 0.01})
        == "4479f0de771e0883d714aad647ccce7b64efa48735e5ed8cad349883f84a778b"
    )
    assert (
        study_fingerprint(r2r_task, 3, 10, {"search": "bo", "commutations": 5})
        == "4076a454cc2e26bbd5a4ff2b3137ce0c225feec1e1a1527447c78f63fcb30a9a"
    )
    # the RAM-GP memory moved from softlanding.sim.gp (0.1) to softlanding.sim.layout
    from softlanding.sim import PreisachMemory

    assert (
        study_fingerprint(commutation_task, 7, 100, {"memory": PreisachMemory((12.5, -3.0), -1.0)})
        == "d3f63b394905a001b2823914c2e46554864de2f3a1e095f5cfcbe37d76732591"
    )


# --------------------------------------------------------------------------- store identity
def _foreign_sqlite(path):
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE customers (name TEXT)")
    con.execute("INSERT INTO customers VALUES ('lab')")
    con.commit()
    con.close()
    return path


def test_unrelated_sqlite_database_refused_untouched(toy_module, tmp_path):
    """An unrelated database used to get the study's tables and a study written into it (exit 0)."""
    db = _foreign_sqlite(tmp_path / "lab.sqlite")
    before = db.read_bytes()
    for call in (lambda: mc.run_study(toy_module.slow_task, 4, 0, store=db, progress=False), lambda: mc.load_study(db)):
        with pytest.raises(
            ParameterError, match="SQLite file of another application .tables: customers.; it was not changed"
        ):
            call()
    assert db.read_bytes() == before


def test_r2r_session_file_refused_as_a_store(toy_module, tmp_path):
    """An R2R session file given as a store used to get tables added, then a traceback."""
    from softlanding.control.session import Session

    db = tmp_path / "session.sqlite"
    Session(db, {"a": 1}).close()
    before = db.read_bytes()
    with pytest.raises(ParameterError, match="another softlanding file .application id 'SLR2'"):
        mc.run_study(toy_module.slow_task, 4, 0, store=db, progress=False)
    assert db.read_bytes() == before


def test_store_carries_the_application_id(toy_module, tmp_path):
    path = tmp_path / "toy.sqlite"
    mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False)
    assert sqlite3.connect(path).execute("PRAGMA application_id").fetchone()[0] == mc.STORE_APPLICATION_ID


def test_reading_a_store_changes_nothing(toy_module, tmp_path):
    """`montecarlo show` used to add tables to the file it read, even one it then refused."""
    import os
    import stat

    path = tmp_path / "toy.sqlite"
    ref = mc.run_study(toy_module.slow_task, 6, 1, chunk_size=2, store=path, progress=False)
    before = path.read_bytes()
    os.chmod(path, stat.S_IRUSR)  # read-only file: reading must not need write access
    try:
        _same(ref, mc.load_study(path))
    finally:
        os.chmod(path, stat.S_IRUSR | stat.S_IWUSR)
    assert path.read_bytes() == before
    empty = tmp_path / "empty.sqlite"
    sqlite3.connect(empty).close()  # a file of 0 bytes
    with pytest.raises(ParameterError, match="no such study file"):
        mc.load_study(empty)
    assert empty.read_bytes() == b""


def test_store_written_before_the_application_id_still_read(toy_module, tmp_path):
    path = tmp_path / "old.sqlite"
    ref = mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False)
    con = sqlite3.connect(path)
    con.execute("PRAGMA application_id=0")  # as version 0.2 wrote it
    con.commit()
    con.close()
    _same(ref, mc.load_study(path))
    mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False)  # resumed: stamped
    assert sqlite3.connect(path).execute("PRAGMA application_id").fetchone()[0] == mc.STORE_APPLICATION_ID


def test_option_mismatch_names_the_option(toy_module, tmp_path):
    """The message used to say "other parameters" without naming the option."""
    path = tmp_path / "toy.sqlite"
    mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False, params={"delay": 0.0})
    with pytest.raises(ParameterError, match=r"holds another study \(delay 0.0 stored, 0.001 asked\); use the options"):
        mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False, params={"delay": 0.001})
    with pytest.raises(ParameterError, match=r"\(seed 1 stored, 2 asked\)"):
        mc.run_study(toy_module.slow_task, 4, 2, chunk_size=2, store=path, progress=False, params={"delay": 0.0})


def test_corrupt_blob_is_one_line(toy_module, tmp_path):
    path = tmp_path / "toy.sqlite"
    mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False)
    con = sqlite3.connect(path)
    con.execute("UPDATE arrays SET data = X'93454e' WHERE start = 2 AND name = 'x'")  # a truncated .npy blob
    con.commit()
    con.close()
    with pytest.raises(ParameterError, match="array 'x' of the chunk from run 2 is damaged") as info:
        mc.load_study(path)
    assert "\n" not in str(info.value)


def test_show_of_a_partial_store_suggests_the_cli_option(toy_module, tmp_path):
    from typer.testing import CliRunner

    from softlanding.cli import app

    path = tmp_path / "toy.sqlite"
    mc.run_study(toy_module.slow_task, 4, 1, chunk_size=2, store=path, progress=False)
    con = sqlite3.connect(path)
    con.execute("DELETE FROM chunks WHERE start = 2")
    con.commit()
    con.close()
    before = path.read_bytes()
    r = CliRunner().invoke(app, ["montecarlo", "show", str(path)])
    assert r.exit_code == 2 and "montecarlo show --partial" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert path.read_bytes() == before
