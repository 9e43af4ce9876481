"""The command-line interface: outputs, --json, --plot, and one-line errors on bad input."""

import json
import math
import subprocess
import sys
import textwrap

import pytest
from typer.testing import CliRunner

from softlanding.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, list(args))


def test_actuators_lists_presets():
    r = run("actuators")
    assert r.exit_code == 0
    for name in ("thesis-table-2.2", "thesis-table-3.1", "thesis-table-6.1", "thesis-table-B.1"):
        assert name in r.output


def test_actuators_show_with_units_and_override():
    r = run("actuators", "show", "thesis-table-3.1", "--set", "z_max=1.4e-3")
    assert r.exit_code == 0, r.output
    assert "z_max" in r.output and "0.0014" in r.output and " m" in r.output
    r = run("actuators", "show", "thesis-table-3.1", "--json")
    assert json.loads(r.output)["R"] == 50.0


def test_simulate_json_contract(tmp_path):
    fig = tmp_path / "sim.png"
    r = run(
        "simulate",
        "--actuator",
        "thesis-table-3.1",
        "--set",
        "z_max=1.4e-3",
        "--operation",
        "making",
        "--voltage",
        "50",
        "--json",
        "--plot",
        str(fig),
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert set(out) >= {"contacts", "bounces"}
    c = out["contacts"][0]
    assert set(c) >= {"time", "position", "velocity"}
    assert c["velocity"] == pytest.approx(-1.572, rel=0.05)
    assert out["bounces"] == 0
    assert fig.exists() and fig.stat().st_size > 10_000


def test_simulate_breaking_and_signal_csv(tmp_path):
    csv = tmp_path / "u.csv"
    csv.write_text("time [s],voltage [V]\n0,50\n0.004,0\n")
    r = run("simulate", "--set", "z_max=1.4e-3", "--signal", str(csv), "--t-end", "0.012", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    positions = [c["position"] for c in out["contacts"]]
    assert 3.99e-4 in positions and 1.4e-3 in positions
    r = run("simulate", "--set", "z_max=1.4e-3", "--operation", "breaking", "--voltage", "0")
    assert r.exit_code == 0 and "impact" in r.output


def test_simulate_csv_is_a_record(tmp_path):
    from softlanding.records import read_record

    f = tmp_path / "sim.csv"
    r = run(
        "simulate",
        "--set",
        "z_max=1.4e-3",
        "--voltage",
        "50",
        "--t-end",
        "0.004",
        "--sample-period",
        "2e-5",
        "--csv",
        str(f),
    )
    assert r.exit_code == 0, r.output
    text = f.read_text().splitlines()
    header = [line for line in text if not line.startswith("#")][0]
    assert header == (
        "time [s],voltage [V],current [A],position [m],contact [-],velocity [m/s],flux [Wb],core_mmf [A],mode [-]"
    )
    rec = read_record(f)
    assert rec.n_samples == 201 and rec.sample_period == pytest.approx(2e-5, rel=1e-12)
    assert rec.metadata["actuator"] == "thesis-table-3.1" and rec.metadata["operation"] == "making"
    assert [k for k, _, _ in rec.motion_intervals()] == ["making"]
    r = run("simulate", "--voltage", "50", "--t-end", "0.004", "--sample-period", "0", "--csv", str(f))
    assert r.exit_code == 2 and "sample_period" in r.output


@pytest.mark.parametrize(
    "args, needle",
    [
        (["simulate", "--actuator", "no-such-valve", "--voltage", "50"], "no-such-valve"),
        (["simulate", "--set", "z_min=2e-3", "--voltage", "50"], "z_min"),
        (["simulate", "--set", "phi_sat=-1", "--voltage", "50"], "phi_sat"),
        (["simulate", "--set", "gamma=1.5", "--voltage", "50"], "gamma"),
        (["simulate", "--set", "bogus=1", "--voltage", "50"], "bogus"),
        (["simulate", "--set", "z_max", "--voltage", "50"], "z_max"),
        (["simulate"], "exactly one input"),
        (["simulate", "--voltage", "50", "--current", "1"], "exactly one input"),
        (["simulate", "--voltage", "50", "--model", "xx"], "model"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(args, needle):
    r = run(*args)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.strip().splitlines() if ln]
    assert len(lines) == 1, r.output
    assert needle in lines[0]
    assert "Traceback" not in r.output


@pytest.mark.parametrize(
    "content, needle",
    [
        ("time,voltage\n0,50\n0.001,nan\n", "line 3"),
        ("time,voltage\n0,50\n0.002,1\n0.001,0\n", "does not increase"),
        ("t,u\n0,50\n", "time"),
        ("time,voltage\n0,abc\n", "line 2"),
        # comments and blank lines count: the NaN is on line 6 of the file (it was reported as line 3 or 4)
        ("# scope export\ntime,voltage\n\n0,50\n# pause\n0.001,nan\n", "line 6: voltage is not finite"),
        ("time,voltage\n0,50\n\n0.001,0\n0.0005,0\n", "line 5: time 0.0005 s does not increase"),
        # a row with more fields than the header was silently cut to the header
        ("time,voltage\n0,50\n0.001,0,7\n", "line 3 has 3 fields, the header has 2"),
    ],
)
def test_bad_signal_csv(tmp_path, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    r = run("simulate", "--signal", str(f))
    assert r.exit_code == 2
    assert needle in r.output and len(r.output.strip().splitlines()) == 1


def test_signal_csv_with_a_byte_order_mark(tmp_path):
    """A spreadsheet's UTF-8 BOM made the header read as '\\ufefftime'."""
    from softlanding.sim import read_signal_csv

    f = tmp_path / "bom.csv"
    f.write_bytes("time [ms],voltage [V]\n0,50\n1,0\n".encode("utf-8-sig"))
    sig = read_signal_csv(f)
    assert sig.quantity == "voltage" and sig.times.tolist() == [0.0, 1e-3]
    r = run("simulate", "--signal", str(f), "--t-end", "2e-3")
    assert r.exit_code == 0, r.output


def test_bad_parameter_file(tmp_path):
    f = tmp_path / "valve.toml"
    f.write_text(
        textwrap.dedent("""
        [actuator]
        name = "broken"
        description = "z_min above z_max"
        m_mov = 1.6e-3
        k_sp = 60
        z_sp = 0.02
        c_f = 0.8
        z_min = 2e-3
        z_max = 1e-3
        R = 50
        N = 1200
        k_eddy = 1630
        R_g0 = 5.594e6
        dR_g0 = 1.105e11
        k1 = 1318
        k2 = 9.735e-3
        R_c0 = 4.41e6
        phi_sat = 2.63e-5
    """)
    )
    r = run("simulate", "--actuator", str(f), "--voltage", "50")
    assert r.exit_code == 2
    assert "z_min" in r.output and len(r.output.strip().splitlines()) == 1


def test_console_script_exit_code():
    """The real entry point (a fresh process) exits non-zero with one line on stderr."""
    p = subprocess.run(
        [sys.executable, "-m", "softlanding.cli", "simulate", "--set", "c=2", "--voltage", "1"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert p.stderr.strip().startswith("error:") and len(p.stderr.strip().splitlines()) == 1


def test_r2r_experiment_and_reduce_commands():
    res = run(
        "r2r", "experiment", "--searches", "nm,bo", "--units", "1", "--sessions", "1", "--commutations", "5", "--json"
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output[res.output.index("{") :])
    assert set(d["improvement"]) == {"nm", "bo"} and set(d["improvement"]["bo"]) == {"5"}
    # an improvement of the normalized making cost, 1 - psi/psi_uncontrolled, is below 1 (a cost is >= 0);
    # (the published values the output carries beside it are a table, not a result to test)
    for name in ("nm", "bo"):
        imp = d["improvement"][name]["5"]
        assert isinstance(imp, float) and math.isfinite(imp) and imp < 1.0
    bad = run("r2r", "experiment", "--searches", "bo,simplex")
    assert bad.exit_code != 0 and "--searches" in bad.output
    red = run("r2r", "reduce", "--order", "thesis", "--json")
    assert red.exit_code == 0, red.output
    steps = json.loads(red.output)
    for op in ("making", "breaking"):
        assert [s["removed"] for s in steps[op]] == ["R_c0", "k_eddy", "k_sp_r"]
    bad = run("r2r", "reduce", "--energy-weight", "-1")
    assert bad.exit_code != 0 and "--energy-weight" in bad.output


def test_unknown_figure_type_refused_before_the_work(tmp_path):
    """`--plot x.xyz` used to fail in matplotlib after the simulation had run (and written --csv)."""
    csv = tmp_path / "out.csv"
    r = run("simulate", "--voltage", "50", "--plot", str(tmp_path / "x.xyz"), "--csv", str(csv))
    assert r.exit_code == 2
    assert r.output.strip().splitlines() == [
        f"error: --plot '{tmp_path / 'x.xyz'}': cannot write a figure of type .xyz; end the name in .png, .svg or .pdf"
    ]
    assert not csv.exists()


@pytest.mark.parametrize("case", ["file-in-the-way", "read-only"])
def test_reproduce_out_that_cannot_be_written(tmp_path, case):
    import os
    import stat

    if case == "file-in-the-way":
        (tmp_path / "taken").write_text("a file, not a folder")
        out = tmp_path / "taken" / "report"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        out = tmp_path / "ro"
        out.mkdir()
        os.chmod(out, stat.S_IRUSR | stat.S_IXUSR)
    r = run("reproduce", "--smoke", "--only", "2", "--out", str(out))
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --out '{out}': cannot write there")


def _commands(group, path=()):
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            yield from _commands(cmd, path + (name,))
        else:
            yield path + (name,), cmd


def test_help_texts_keep_their_units():
    """Rich markup swallowed "[s]" and "[m]" ("Simulated time .")."""
    import re

    import typer

    from softlanding.cli import app

    root = typer.main.get_command(app)
    checked = 0
    for path, cmd in _commands(root):
        units = {u for p in cmd.params for u in re.findall(r"\[[^\]]+\]", getattr(p, "help", None) or "")}
        if not units:
            continue
        out = " ".join(run(*path, "--help").output.split())
        for u in units:
            assert " ".join(u.split()) in out, (path, u)
        checked += 1
    assert checked >= 10
