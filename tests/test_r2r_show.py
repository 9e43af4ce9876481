"""``r2r show``: a session summarized and plotted from a read-only open, also while ``r2r run``
is running it; ``trajectory --signal-out`` checked against the actuator's supply range."""

import json
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.control.session import SessionError, read_session

PY = sys.executable
runner = CliRunner()

SLOW_PLANT = textwrap.dedent("""
    import json, sys, time
    for line in sys.stdin:
        m = json.loads(line)
        if m["type"] == "hello":
            print(json.dumps({"type": "hello", "protocol": 1}), flush=True)
        elif m["type"] == "apply":
            time.sleep(0.3)
            t = m["time"]
            cost = 1e6 * (t[1] - 1.0e-3) ** 2 + 1e-3 if len(t) > 2 else 1.0
            print(json.dumps({"type": "result", "cost": cost}), flush=True)
        elif m["type"] == "close":
            break
""")


def test_show_while_the_session_runs(tmp_path):
    plant = tmp_path / "plant.py"
    plant.write_text(SLOW_PLANT)
    db = tmp_path / "s.sqlite"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(
        [
            PY,
            "-m",
            "softlanding",
            "r2r",
            "run",
            "--plant",
            f"{PY} {plant}",
            "--db",
            str(db),
            "--commutations",
            "12",
            "--search",
            "nm",
            "--input",
            "voltage",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        seen = []
        deadline = time.monotonic() + 240
        while proc.poll() is None and time.monotonic() < deadline:
            if db.exists():
                r = runner.invoke(app, ["r2r", "show", "--db", str(db), "--json"])
                if r.exit_code == 0:
                    d = json.loads(r.stdout)
                    n = d["operations"]["making"]["evaluated"]
                    if 0 < n < 12:
                        seen.append(n)
            time.sleep(0.2)
        out, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert seen, "show never saw a partial session"
    assert seen == sorted(seen)
    # one live line per commutation and operation
    live = [x for x in err.splitlines() if x.startswith("commutation")]
    assert len(live) == 24 and all("running average" in x and "best so far" in x for x in live)
    # the final summary agrees with the running averages and bests computed here
    s = read_session(db)
    for op in ("making", "breaking"):
        c = s["operations"][op]["cost"]
        assert c.size == 12
        assert np.allclose(s["operations"][op]["running_average"], np.cumsum(c) / np.arange(1, 13))
        assert np.allclose(s["operations"][op]["best"], [c[: k + 1].min() for k in range(12)])
        last = [x for x in live if f" {op} " in x][-1]
        assert f"best so far {c.min():.4g}" in last


def test_show_reads_without_writing(tmp_path):
    db = tmp_path / "s.sqlite"
    r = runner.invoke(
        app, ["r2r", "run", "--db", str(db), "--commutations", "3", "--search", "nm", "--input", "voltage", "--json"]
    )
    assert r.exit_code == 0, r.output
    before = db.read_bytes()
    os.chmod(db, 0o444)
    try:
        png = tmp_path / "s.png"
        r = runner.invoke(app, ["r2r", "show", "--db", str(db), "--plot", str(png)])
        assert r.exit_code == 0, r.output
        assert "3 evaluated" in r.output and png.stat().st_size > 10_000
    finally:
        os.chmod(db, 0o644)
    assert db.read_bytes() == before


def test_show_bad_files(tmp_path):
    r = runner.invoke(app, ["r2r", "show", "--db", str(tmp_path / "none.sqlite")])
    assert r.exit_code == 2 and "no such session file" in r.output
    bad = tmp_path / "bad.sqlite"
    bad.write_text("not a database")
    r = runner.invoke(app, ["r2r", "show", "--db", str(bad)])
    assert r.exit_code == 2 and "not an SQLite file" in r.output
    with pytest.raises(SessionError):
        read_session(bad)


def test_signal_out_checked_against_supply_range(tmp_path):
    awg = tmp_path / "awg.csv"
    r = runner.invoke(app, ["trajectory", "--set", "z_max=1.4e-3", "--bounds", "-80,80", "--signal-out", str(awg)])
    assert r.exit_code == 2 and "outside the supply range" in r.output and "u_max = 45" in r.output
    assert not awg.exists()
    r = runner.invoke(
        app, ["trajectory", "--set", "z_max=1.4e-3", "--signal-out", str(awg), "--sample-rate", "5e5", "--json"]
    )
    assert r.exit_code == 0, r.output
    fc = json.loads(r.stdout)["full_cycle"]
    lo, hi = fc["voltage_range"]
    assert -45.0 <= lo and hi <= 45.0 and fc["sample_rate"] == 5e5
    t = np.loadtxt(awg, delimiter=",", comments="#", skiprows=1, usecols=0)
    assert np.allclose(np.diff(t)[:-1], 2e-6)  # the last sample is t_end (design/fullcycle.py)
