"""Live R2R sessions: SIGKILL at random commutations and resume, bad plants, bad session files,
and the microphone cost (4.77)."""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from softlanding.control.r2r import (
    BangBangParametrization,
    ExternalPlant,
    PlantError,
    PlantProtocolWarning,
    audio_cost,
    voltage_input,
)
from softlanding.control.session import Session, SessionError

PY = sys.executable

PLANT = textwrap.dedent("""
    import json, sys, time, os
    mode = os.environ.get("PLANT_MODE", "ok")
    version = int(os.environ.get("PLANT_PROTOCOL", "2"))
    delay = float(os.environ.get("PLANT_DELAY", "0"))  # seconds per answer (a slow lab plant)
    answered = 0
    def answer(m, **kw):
        out = {**kw, "id": m["id"]} if version >= 2 else kw
        if mode == "wrong-id" and m["type"] == "apply":
            out["id"] = m["id"] + 1
        print(json.dumps(out), flush=True)
    for line in sys.stdin:
        m = json.loads(line)
        if m["type"] == "hello":
            answer(m, type="hello", protocol=version)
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
                answer(m, type="result", audio={"sample_rate": 1000.0, "samples": [0.0, 0.1, 1.0, 0.5] + [0.0] * 20})
            elif mode.startswith("audio:"):
                answer(m, type="result", audio=json.loads(mode[6:]))
            else:
                answer(m, type="result", cost=cost)
            answered += 1
            if mode == "extra" and answered == 1:
                # one line too many after the first answer (a debug print left on stdout)
                answer(m, type="result", cost=123.0)
        elif m["type"] == "close":
            break
""")


@pytest.fixture
def plant_script(tmp_path):
    p = tmp_path / "plant.py"
    p.write_text(PLANT)
    return p


def _cmd(db, plant_script, J, search="bo"):
    return [
        PY,
        "-m",
        "softlanding",
        "r2r",
        "run",
        "--plant",
        f"{PY} {plant_script}",
        "--db",
        str(db),
        "--commutations",
        str(J),
        "--search",
        search,
        "--input",
        "voltage",
        "--json",
    ]


def _decisions(db):
    import sqlite3

    con = sqlite3.connect(db)
    rows = con.execute(
        "SELECT commutation, operation, decision, cost FROM evaluations ORDER BY commutation, operation"
    ).fetchall()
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
        p = subprocess.Popen(
            _cmd(db, plant_script, J, search), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=slow
        )
        # kill after a random number of committed operations beyond the current count
        before = len(_decisions(db)) if db.exists() and db.stat().st_size else 0
        goal = before + int(rng.integers(1, 8))
        if goal > 2 * J - 3:  # too close to the end to kill reliably: let this attempt finish
            goal = math.inf
        # no deadline: a cold compile cache may delay the first commit by a minute; the session ends anyway
        while p.poll() is None:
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
    with pytest.raises(PlantError, match="did not answer within 1 s"):
        pl.evaluate(0, voltage_input(BangBangParametrization("making"), [0.5, 0.5]))
    # the hung plant (asleep for 60 s) was stopped, not waited for (no wall-clock assert: the
    # process state says it)
    assert pl.proc.poll() is not None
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
    assert audio_cost(x, fs) == pytest.approx(0.001 * (1 - math.e**-10), rel=0.03)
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


def _making():
    return voltage_input(BangBangParametrization("making"), [0.5, 0.5])


def test_plant_with_an_extra_line_is_out_of_step(plant_script):
    """A plant that printed one extra result line used to shift every later cost by one request."""
    with ExternalPlant([PY, str(plant_script)], env=dict(os.environ, PLANT_MODE="extra")) as pl:
        pl.evaluate(0, _making())
        with pytest.raises(PlantError, match="plant is out of step: its output line 3 ") as info:
            pl.evaluate(0, _making())
    assert "\n" not in str(info.value)


def test_plant_answering_another_id_is_out_of_step(plant_script):
    with ExternalPlant([PY, str(plant_script)], env=dict(os.environ, PLANT_MODE="wrong-id")) as pl:
        with pytest.raises(PlantError, match="its output line 2 answers id 2, the request was id 1"):
            pl.evaluate(0, _making())


def test_version_1_plant_served_with_a_warning(plant_script):
    env = dict(os.environ, PLANT_PROTOCOL="1")
    with pytest.warns(PlantProtocolWarning, match="protocol version 1"):
        pl = ExternalPlant([PY, str(plant_script)], env=env)
    with pl:
        assert pl.protocol == 1
        assert pl.evaluate(0, _making()).cost > 0
    # an extra line that arrives before the next request is refused for version 1 too
    env["PLANT_MODE"] = "extra"
    with pytest.warns(PlantProtocolWarning):
        pl = ExternalPlant([PY, str(plant_script)], env=env)
    with pl:
        pl.evaluate(0, _making())
        time.sleep(0.5)  # version 1 has no ids: only a line already written can be detected
        with pytest.raises(PlantError, match="out of step"):
            pl.evaluate(0, _making())


def test_out_of_step_plant_stores_nothing_wrong_via_cli(tmp_path, plant_script):
    db = tmp_path / "s.sqlite"
    r = subprocess.run(
        _cmd(db, plant_script, 3), capture_output=True, text=True, env=dict(os.environ, PLANT_MODE="extra"), timeout=300
    )
    assert r.returncode == 2 and "out of step" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()[-1]) > 0
    assert [(j, op) for j, op, _, _ in _decisions(db)] == [(0, "making")]  # the extra value was not stored


@pytest.mark.parametrize(
    "audio",
    [
        '{"samples": "loud", "sample_rate": 1000}',
        '{"samples": [1, [2]], "sample_rate": 1}',
        '{"samples": [0.1, 0.2]}',
        "[1, 2, 3]",
        '{"samples": [0.1], "sample_rate": "fast"}',
    ],
)
def test_malformed_audio_is_one_plant_error(plant_script, audio):
    with ExternalPlant([PY, str(plant_script)], env=dict(os.environ, PLANT_MODE="audio:" + audio)) as pl:
        with pytest.raises(PlantError, match="plant 'audio' must be"):
            pl.evaluate(0, _making())


@pytest.mark.parametrize("command,message", [("python 'unbalanced", "cannot be parsed"), ("", "empty")])
def test_bad_plant_command_refused(command, message):
    from softlanding.errors import ParameterError

    with pytest.raises(ParameterError, match=message):
        ExternalPlant(command)


@pytest.mark.parametrize("timeout", [-1.0, 0.0, math.nan])
def test_bad_timeout_refused_before_the_plant_starts(timeout):
    from softlanding.errors import ParameterError

    with pytest.raises(ParameterError, match="timeout"):
        ExternalPlant(["/nonexistent/plant"], timeout=timeout)


@pytest.mark.parametrize(
    "args,message", [(["--timeout", "-1"], "timeout = -1.0 s"), (["--plant", "python 'unbalanced"], "cannot be parsed")]
)
def test_bad_plant_options_refused_before_the_session_file_is_written(tmp_path, plant_script, args, message):
    from typer.testing import CliRunner

    from softlanding.cli import app

    db = tmp_path / "s.sqlite"
    base = [
        "r2r",
        "run",
        "--plant",
        f"{PY} {plant_script}",
        "--db",
        str(db),
        "--commutations",
        "2",
        "--input",
        "voltage",
    ]
    r = CliRunner().invoke(app, base + args)
    assert r.exit_code == 2
    assert message in r.output and len(r.output.strip().splitlines()) == 1
    assert not db.exists()


def test_version_1_plant_warned_by_the_cli(tmp_path, plant_script):
    db = tmp_path / "s.sqlite"
    r = subprocess.run(
        _cmd(db, plant_script, 1), capture_output=True, text=True, env=dict(os.environ, PLANT_PROTOCOL="1"), timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert "warning: the plant speaks protocol version 1" in r.stderr


def test_second_process_on_a_session_is_refused_naming_the_holder(tmp_path, plant_script):
    """Two `r2r run` on one file used to start two plants (a rig actuated twice) before one failed."""
    db = tmp_path / "s.sqlite"
    holder = Session(db, {"a": 1})
    try:
        with pytest.raises(SessionError, match=rf"in use by another process \(PID {os.getpid()}\)"):
            Session(db, {"a": 1})
        mark = tmp_path / "plant-started"
        plant = f"{PY} -c \"open('{mark}', 'w')\""
        r = subprocess.run(
            [
                PY,
                "-m",
                "softlanding",
                "r2r",
                "run",
                "--plant",
                plant,
                "--db",
                str(db),
                "--commutations",
                "1",
                "--input",
                "voltage",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 2 and f"PID {os.getpid()}" in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert not mark.exists()  # refused before its plant started
    finally:
        holder.close()
    Session(db, {"a": 1}).close()  # released on close
    assert not (tmp_path / "s.sqlite.lock").exists()


def test_new_file_raced_by_two_sessions(tmp_path):
    """On a new file the loser used to report "corrupt (table meta already exists)"."""
    db = tmp_path / "new.sqlite"
    first = Session(db, {"a": 1})
    with pytest.raises(SessionError, match="in use by another process"):
        Session(db, {"a": 1})
    first.close()


def _corrupt_session(tmp_path):
    import sqlite3

    db = tmp_path / "c.sqlite"
    s = Session(db, {"a": 1})
    for j in range(300):  # several pages of rows
        s.commit(j, "making", [0.1] * 8, 1.0, {"pad": "x" * 200}, None)
    s.close()
    page = sqlite3.connect(db).execute("PRAGMA page_size").fetchone()[0]
    raw = bytearray(db.read_bytes())
    first = next(k for k in range(2, len(raw) // page) if raw[k * page] in (2, 5, 10, 13))  # a b-tree page
    raw[first * page + 7] = 200  # its count of fragmented free bytes: SQLite still opens the file
    db.write_bytes(bytes(raw))
    check = sqlite3.connect(f"file:{db}?mode=ro", uri=True).execute("PRAGMA quick_check").fetchall()
    assert check != [("ok",)]  # quick_check answers (it does not raise): the case that used to be ignored
    return db


def test_session_with_a_corrupt_page_refused_untouched(tmp_path):
    """quick_check's answer used to be ignored and metadata then written into the corrupt file."""
    db = _corrupt_session(tmp_path)
    before = db.read_bytes()
    with pytest.raises(SessionError, match="damaged"):
        Session(db, {"a": 1})
    assert db.read_bytes() == before


def test_plant_command_can_be_corrected_and_session_extended(tmp_path, plant_script):
    """A typo in the first --plant pinned the session to it; a larger --commutations was refused."""
    import sqlite3

    db = tmp_path / "s.sqlite"
    typo = [
        PY,
        "-m",
        "softlanding",
        "r2r",
        "run",
        "--plant",
        f"{PY} {plant_script}.typo",
        "--db",
        str(db),
        "--commutations",
        "2",
        "--search",
        "nm",
        "--input",
        "voltage",
        "--json",
    ]
    r = subprocess.run(typo, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    r = subprocess.run(_cmd(db, plant_script, 2, "nm"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(_cmd(db, plant_script, 3, "nm"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(_decisions(db)) == 6
    changes = json.loads(sqlite3.connect(db).execute("SELECT value FROM meta WHERE key='changes'").fetchone()[0])
    assert [(c["change"], c["to"]) for c in changes] == [("plant_command", f"{PY} {plant_script}"), ("commutations", 3)]
