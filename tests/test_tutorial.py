"""docs/tutorial.md runs: every ```bash block is executed in order in a fresh folder (the R2R
session at 3 instead of 40 commutations), and the numbers the tutorial's argument rests on are
checked on what the run produced."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
PY = sys.executable
#: The reduced size of the suite: options replaced in the tutorial's commands.
REDUCED = {"--commutations 40": "--commutations 3"}


def commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", TUTORIAL.read_text(encoding="utf-8"), flags=re.S)
    out = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip() and not line.lstrip().startswith("#"):
                out.append(line.strip())
    return out


def shell(cmd: str) -> str:
    for full, reduced in REDUCED.items():
        cmd = cmd.replace(full, reduced)
    cmd = cmd.replace("examples/", f"{ROOT}/examples/")
    cmd = re.sub(r"(^|\"|\s)python ", lambda m: f"{m.group(1)}{shlex.quote(PY)} ", cmd)
    cmd = re.sub(r"(^|\s)softlanding ", lambda m: f"{m.group(1)}{shlex.quote(PY)} -m softlanding ", cmd)
    return cmd


@pytest.fixture(scope="module")
def tutorial_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("tutorial")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), *sys.path]), MPLBACKEND="Agg")
    outputs = {}
    for cmd in commands():
        p = subprocess.run(shell(cmd), shell=True, cwd=work, env=env, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, f"{cmd}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
        outputs[cmd] = p.stdout + p.stderr
    return work, outputs


def test_every_block_runs_and_makes_its_files(tutorial_run):
    work, outputs = tutorial_run
    assert len(outputs) >= 15
    for name in (
        "my-valve.toml",
        "gap.csv",
        "record.csv",
        "awg-making.csv",
        "awg-breaking.csv",
        "session.sqlite",
        "motion.csv",
    ):
        assert (work / name).stat().st_size > 0, name
    for fig in ("core-fit.png", "pos-making.png", "r2r-session.png"):
        assert (work / fig).stat().st_size > 10_000, fig
    # the incomplete file is reported with field, unit and command
    shown = next(v for k, v in outputs.items() if k.startswith("softlanding actuators show my-valve.toml ||"))
    assert "R_g0 [1/H]" in shown and "actuators show" in shown


def test_identification_recovers_the_true_valve(tutorial_run):
    """Every identified parameter within 5 % of the truth; the gap's 95 % intervals cover it (the
    core's do not: measured bias of the flux estimate, stated in the tutorial)."""
    from softlanding.model import load_actuator
    from softlanding.model.parameters import read_actuator_table

    work, _ = tutorial_run
    true = load_actuator(str(ROOT / "examples" / "lab_valve" / "true_valve.toml"))
    values, ident = read_actuator_table(work / "my-valve.toml")
    for k in ("R_g0", "dR_g0", "k1", "k2", "R", "R_c0", "phi_sat"):
        assert abs(values[k] / getattr(true, k) - 1) < 0.05, k
    for k, std in ident["gap"]["std"].items():
        assert abs(values[k] - getattr(true, k)) <= 1.96 * std, k
    assert ident["gap"]["nrmse_reluctance"] < 2e-3 and ident["gap"]["nrmse_derivative"] < 2e-3
    assert ident["core_fk"]["converged"] and ident["core_fk"]["data"] == "record.csv"


def test_open_loop_and_sensitivity_numbers(tutorial_run):
    work, outputs = tutorial_run
    rows = json.loads((work / "sensitivity.json").read_text())
    free = rows["uncontrolled pulse"]
    model = rows["datasheet + identified (the tutorial's model)"]
    known = rows["... with the true m_mov, k_sp, c_f, k_eddy (identified gap and core)"]
    # breaking lands below half the uncontrolled pulse from the tutorial's model
    assert abs(model["breaking"]) < 0.5 * abs(free["breaking"])
    # with the mechanics right, both operations do (the tutorial's claim)
    for op in ("making", "breaking"):
        assert abs(known[op]) < 0.5 * abs(free[op]), op
    # the simulate blocks print the same making landing as the script
    sim = next(v for k, v in outputs.items() if "--signal awg-making.csv" in k and "--csv" not in k)
    v = float(re.search(r"impact .* v = ([+-][0-9.]+) m/s", sim).group(1))
    assert v == pytest.approx(model["making"], abs=1e-3)


def test_r2r_session_records_the_valve(tutorial_run):
    from softlanding.control.session import read_session

    work, outputs = tutorial_run
    s = read_session(work / "session.sqlite")
    assert s["config"]["actuator"]["name"] == "my-valve" and s["commutations"] == 3
    assert all(s["operations"][op]["cost"].size == 3 for op in ("making", "breaking"))
    run = next(v for k, v in outputs.items() if k.startswith("softlanding r2r run"))
    assert "Algorithm 4.4 removed" in run and run.count("best so far") == 6


def test_estimated_contact_velocity_covers_the_impact(tutorial_run):
    work, outputs = tutorial_run
    sim = next(v for k, v in outputs.items() if "--csv motion.csv" in k)
    true_v = float(re.search(r"impact .* v = ([+-][0-9.]+) m/s", sim).group(1))
    est = next(v for k, v in outputs.items() if k.startswith("softlanding estimate run"))
    m = re.search(r"estimated contact velocity ([+-][0-9.]+) ± ([0-9.e-]+) m/s", est)
    v, std = float(m.group(1)), float(m.group(2))
    assert abs(v - true_v) <= 2 * std and std < 0.2 * abs(true_v)
