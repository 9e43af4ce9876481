"""Live R2R sessions: SIGKILL at random commutations and resume, bad plants, bad session files,
and the microphone cost (4.77)."""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from softlanding.control.r2r import ExternalPlant, PlantError, audio_cost
from softlanding.control.session import Session, SessionError

PY = sys.executable

PLANT = textwrap.dedent("""
    import json, sys, time, os
    mode = os.environ.get("PLANT_MODE", "ok")
    delay = float(os.environ.get("PLANT_DELAY", "0"))  # seconds per answer (a slow lab plant)
    for line in sys.stdin:
        m = json.loads(line)
        if m["type"] == "hello":
            print(json.dumps({"type": "hello", "protocol": 1}), flush=True)
        elif m["type"] == "apply":
            if mode == "garbage":
                print("hello there", flush=True); continue
            if mode == "die":
                sys.exit(3)
            if mode == "hang":
                time.sleep(60)
            time.sleep(delay)
            t = m["time"]
            t1 = t[1] if len(t) > 2 else 0.0
            t2 = (t[2] - t[1]) if len(t) > 3 else 0.0
            target = (1.1e-3, 0.6e-3) if m["operation"] == "making" else (0.8e-3, 0.9e-3)
            cost = 1e6 * ((t1 - target[0]) ** 2 + (t2 - target[1]) ** 2) + 1e-3
            if mode == "audio":
                print(json.dumps({"type": "result", "audio": {"sample_rate": 1000.0,
                                  "samples": [0.0, 0.1, 1.0, 0.5] + [0.0] * 20}}), flush=True)
            else:
                print(json.dumps({"type": "result", "cost": cost}), flush=True)
        elif m["type"] == "close":
            break
""")


@pytest.fixture
def plant_script(tmp_path):
    p = tmp_path / "plant.py"
    p.write_text(PLANT)
    return p


def _cmd(db, plant_script, J, search="bo"):
    return [PY, "-m", "softlanding", "r2r", "run", "--plant", f"{PY} {plant_script}", "--db", str(db),
            "--commutations", str(J), "--search", search, "--input", "voltage", "--json"]


def _decisions(db):
    import sqlite3

    con = sqlite3.connect(db)
    rows = con.execute("SELECT commutation, operation, decision, cost FROM evaluations "
                       "ORDER BY commutation, operation").fetchall()
    con.close()
    return rows


@pytest.mark.parametrize("search", ["bo", "nm"])
def test_sigkill_and_resume_identical(tmp_path, plant_script, search):
    J = 16
    ref_db = tmp_path / "ref.sqlite"
    r = subprocess.run(_cmd(ref_db, plant_script, J, search), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ref = _decisions(ref_db)
    assert len(ref) == 2 * J
    db = tmp_path / "killed.sqlite"
    rng = np.random.default_rng(1 if search == "bo" else 2)
    kills = 0
    # a plant that takes 10 ms per answer, so that the watcher below (polling the database every
    # 10 ms) reliably catches the session mid-way even when the machine is loaded
    slow = {**os.environ, "PLANT_DELAY": "0.01"}
    for attempt in range(12):
        p = subprocess.Popen(_cmd(db, plant_script, J, search), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, env=slow)
        # kill after a random number of committed operations beyond the current count
        before = len(_decisions(db)) if db.exists() and db.stat().st_size else 0
        goal = before + int(rng.integers(1, 8))
        if goal > 2 * J - 3:  # too close to the end to kill reliably: let this attempt finish
            goal = math.inf
        t0 = time.time()
        while p.poll() is None and time.time() - t0 < 120:
            try:
                n = len(_decisions(db)) if db.exists() and db.stat().st_size else 0
            except Exception:
                n = 0
            if n >= goal:
                os.kill(p.pid, signal.SIGKILL)
                kills += 1
                break
            time.sleep(0.01)
        p.wait()
        if p.returncode == 0:
            break
    assert kills >= 2
    got = _decisions(db)
    assert [(j, op) for j, op, _, _ in got] == [(j, op) for j, op, _, _ in ref]  # none lost or duplicated
    assert got == ref  # identical decisions and costs


def test_bad_plants_reported_and_session_resumable(tmp_path, plant_script):
    db = tmp_path / "s.sqlite"
    env = dict(os.environ)
    for mode, msg in (("garbage", "garbage"), ("die", "exit")):
        env["PLANT_MODE"] = mode
        r = subprocess.run(_cmd(db, plant_script, 3), capture_output=True, text=True, env=env, timeout=120)
        assert r.returncode == 2 and msg in (r.stdout + r.stderr)
    env["PLANT_MODE"] = "ok"
    r = subprocess.run(_cmd(db, plant_script, 3), capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert len(_decisions(db)) == 6


def test_hung_plant_times_out(plant_script):
    env = dict(os.environ, PLANT_MODE="hang")
    from softlanding.control.r2r import BangBangParametrization, voltage_input

    pl = ExternalPlant([PY, str(plant_script)], timeout=1.0, env=env)
    t0 = time.time()
    with pytest.raises(PlantError, match="did not answer within 1 s"):
        pl.evaluate(0, voltage_input(BangBangParametrization("making"), [0.5, 0.5]))
    assert time.time() - t0 < 10
    pl.close()


def test_audio_plant_cost(plant_script):
    env = dict(os.environ, PLANT_MODE="audio")
    from softlanding.control.r2r import BangBangParametrization, voltage_input

    with ExternalPlant([PY, str(plant_script)], env=env) as pl:
        ev = pl.evaluate(0, voltage_input(BangBangParametrization("making"), [0.5, 0.5]))
    # trigger: first sample > max/5 = 0.2 is index 2; window 0.01 s at 1 kHz = 10 samples
    assert ev.cost == pytest.approx((1.0 + 0.25) / 1000.0)


def test_audio_cost_formula():
    fs = 200_000.0
    t = np.arange(0, 0.05, 1 / fs)
    x = np.where(t >= 0.01, np.exp(-(t - 0.01) / 0.002), 0.0)
    # analytic ∫_0^0.01 exp(-2 s/0.002) ds = 0.001 (1 - e^-10)
    assert audio_cost(x, fs) == pytest.approx(0.001 * (1 - math.e ** -10), rel=0.03)
    with pytest.raises(PlantError, match="sample_rate"):
        audio_cost(x, -1)


def test_corrupt_and_foreign_files_refused(tmp_path):
    import sqlite3

    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not a database at all" * 10)
    with pytest.raises(SessionError, match="not an SQLite file"):
        Session(bad, {"a": 1})
    foreign = tmp_path / "foreign.sqlite"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(SessionError, match="another application"):
        Session(foreign, {"a": 1})
    ok = tmp_path / "ok.sqlite"
    Session(ok, {"a": 1}).close()
    with pytest.raises(SessionError, match="another configuration"):
        Session(ok, {"a": 2})
    trunc = tmp_path / "trunc.sqlite"
    trunc.write_bytes(ok.read_bytes()[:200])
    with pytest.raises(SessionError):
        Session(trunc, {"a": 1})
