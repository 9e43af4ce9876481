"""``--actuator NAME_OR_FILE`` and ``--set`` mean the same on every command that takes them: each
command is run with a TOML file, and where the command is cheap the file gives the same numbers as
the preset with the same change made by ``--set``."""

import json

import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.model import preset

runner = CliRunner()


def run(*args):
    r = runner.invoke(app, [str(a) for a in args])
    return r


def ok_json(*args):
    r = run(*args, "--json")
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("act")
    # Table 3.1 with a 5 % heavier armature and the 1.4 mm stroke: a valve that is not a preset
    p31 = d / "heavy.toml"
    preset("thesis-table-3.1").with_overrides(name="heavy", m_mov=1.05 * 1.6e-3, z_max=1.4e-3).to_toml(p31)
    pB1 = d / "b1.toml"
    preset("thesis-table-B.1").with_overrides(name="b1-file").to_toml(pB1)
    p61 = d / "t61.toml"
    preset("thesis-table-6.1").with_overrides(name="t61-file").to_toml(p61)
    return {"heavy": p31, "b1": pB1, "t61": p61}


def test_shared_definition_in_help():
    for cmd in (
        ["simulate"],
        ["trajectory"],
        ["montecarlo", "open-loop"],
        ["smc", "convergence"],
        ["smc", "simulate"],
        ["smc", "sweep"],
        ["r2r", "run"],
        ["r2r", "study"],
        ["r2r", "reduce"],
        ["estimate", "run"],
        ["estimate", "study"],
    ):
        r = run(*cmd, "--help")
        assert r.exit_code == 0, cmd
        text = " ".join(r.output.split())
        assert "NAME_OR_FILE" in text and "NAME=VALUE" in text, cmd


def test_simulate_file_equals_preset_with_set(files):
    a = ok_json("simulate", "--actuator", files["heavy"], "--voltage", "50")
    b = ok_json(
        "simulate",
        "--actuator",
        "thesis-table-3.1",
        "--set",
        f"m_mov={1.05 * 1.6e-3!r}",
        "--set",
        "z_max=1.4e-3",
        "--voltage",
        "50",
    )
    assert a["contacts"] == b["contacts"]
    c = ok_json("simulate", "--actuator", "thesis-table-3.1", "--set", "z_max=1.4e-3", "--voltage", "50")
    assert c["contacts"][0]["time"] < a["contacts"][0]["time"]  # the heavier armature is slower


def test_trajectory_file_equals_preset_with_set(files):
    a = ok_json("trajectory", "--actuator", files["heavy"], "--operation", "making", "--t-final", "3.5e-3")
    b = ok_json(
        "trajectory",
        "--set",
        f"m_mov={1.05 * 1.6e-3!r}",
        "--set",
        "z_max=1.4e-3",
        "--operation",
        "making",
        "--t-final",
        "3.5e-3",
    )
    assert a["expected_contact_velocity"] == pytest.approx(b["expected_contact_velocity"], rel=1e-9)


def test_montecarlo_open_loop_with_file(files):
    out = ok_json(
        "montecarlo",
        "open-loop",
        "--actuator",
        files["heavy"],
        "--method",
        "uncontrolled",
        "--runs",
        "8",
        "--no-progress",
    )
    assert out["actuator"] == "heavy" and out["n_runs"] == 8


def test_smc_commands_with_file(files):
    a = ok_json("smc", "simulate", "--actuator", files["heavy"], "--sample-rate", "1e5")
    b = ok_json("smc", "simulate", "--set", f"m_mov={1.05 * 1.6e-3!r}", "--sample-rate", "1e5")
    assert a["operations"] == b["operations"]  # smc's default is Table 3.1 with z_max = 1.4 mm
    c = ok_json("smc", "convergence", "--actuator", files["heavy"], "--tau-mov", "4e-3")
    assert c["tau_mov"] == 4e-3
    s = ok_json("smc", "sweep", "--actuator", files["heavy"], "--periods", "1e-5")
    assert [row["sample_period"] for row in s["rows"]] == [1e-5]


def test_r2r_reduce_study_and_run_with_file(files, tmp_path):
    red = ok_json("r2r", "reduce", "--actuator", files["heavy"])
    assert set(red) == {"making", "breaking"} and red["making"]
    st = ok_json(
        "r2r",
        "study",
        "--actuator",
        files["heavy"],
        "--runs",
        "2",
        "--commutations",
        "3",
        "--processes",
        "1",
        "--search",
        "nm",
    )
    assert st["actuator"] == "heavy" and len(st["making"]["mean"]) == 3
    db = tmp_path / "s.sqlite"
    r = run(
        "r2r",
        "run",
        "--actuator",
        files["b1"],
        "--input",
        "voltage",
        "--db",
        db,
        "--commutations",
        "3",
        "--search",
        "nm",
    )
    assert r.exit_code == 0, r.output
    lines = [x for x in r.stderr.splitlines() if x.startswith("commutation")]
    assert len(lines) == 6 and "running average" in lines[-1] and "best so far" in lines[-1]
    import sqlite3

    con = sqlite3.connect(db)
    config = json.loads(con.execute("SELECT value FROM meta WHERE key='config'").fetchone()[0])
    setup = json.loads(con.execute("SELECT value FROM meta WHERE key='setup'").fetchone()[0])
    con.close()
    assert config["actuator"]["name"] == "b1-file" and setup["actuator"]["name"] == "b1-file"
    # resuming the session with another valve is refused
    r = run(
        "r2r",
        "run",
        "--actuator",
        files["b1"],
        "--set",
        "R=60",
        "--input",
        "voltage",
        "--db",
        db,
        "--commutations",
        "4",
        "--search",
        "nm",
    )
    assert r.exit_code == 2 and "actuator" in r.output


def test_r2r_needs_what_its_input_needs(tmp_path):
    p = tmp_path / "nosupply.toml"
    preset("thesis-table-3.1").with_overrides(name="nosupply", u_min=None, u_max=None).to_toml(p)
    r = run("r2r", "run", "--actuator", p, "--input", "voltage", "--db", tmp_path / "x.sqlite", "--commutations", "2")
    assert r.exit_code == 2 and "u_min [V]" in r.output and "r2r run" in r.output


def test_estimate_run_and_study_with_file(files, tmp_path):
    rec = tmp_path / "ref.csv"
    assert run("estimate", "reference", "--out", rec, "--seed", "1").exit_code == 0
    a = ok_json("estimate", "run", "--data", rec, "--actuator", files["t61"], "--no-plot", "--out", tmp_path / "a.csv")
    b = ok_json("estimate", "run", "--data", rec, "--no-plot", "--out", tmp_path / "b.csv")
    assert a["nrmse"] == b["nrmse"]
    s = ok_json(
        "estimate",
        "study",
        "--actuator",
        files["t61"],
        "--delta-eps",
        "0.1",
        "--runs",
        "4",
        "--tune-runs",
        "2",
        "--q-method",
        "residual",
    )
    assert set(s["estimators"]) == {"ekf", "ertss", "ertss-no-ei", "ertss-no-ef"}
