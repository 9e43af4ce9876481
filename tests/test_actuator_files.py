"""Actuator files written and updated by the toolkit: the template of ``actuators new``, the
in-place update of ``identify --out`` (every other field and comment kept) and the messages on a
file that misses a field a command needs."""

import re

import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.errors import ParameterError
from softlanding.model import FIELD_INFO, preset
from softlanding.model.parameters import (
    actuator_template,
    read_actuator_table,
    update_actuator_file,
)

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def fill(text: str, values: dict) -> str:
    """Uncomment the template lines of ``values`` as a user would."""
    for key, value in values.items():
        text, n = re.subn(rf"^#{key} =.*$", f"{key} = {value!r}", text, count=1, flags=re.MULTILINE)
        assert n == 1, key
    return text


def test_template_documents_every_field(tmp_path):
    out = tmp_path / "v.toml"
    r = run("actuators", "new", "--out", out)
    assert r.exit_code == 0, r.output
    text = out.read_text()
    for name, info in FIELD_INFO.items():
        doc = [line for line in text.splitlines() if line.startswith(f"# {name} [")]
        assert len(doc) == 1, name
        assert f"[{info.unit}]" in doc[0] and info.symbol in doc[0] and info.equation in doc[0]
        assert ("REQUIRED" in doc[0]) == info.required
        assert re.search(rf"^#{name} =", text, re.MULTILINE), name
    assert "RAM-FK (--model fk)" in text and "RAM-JA (--model ja)" in text
    # never overwritten without --force
    r = run("actuators", "new", "--out", out)
    assert r.exit_code == 2 and "exists" in r.output


def test_filled_template_loads_back_as_the_preset(tmp_path):
    ref = preset("thesis-table-3.1")
    values = {f: getattr(ref, f) for f in FIELD_INFO if getattr(ref, f) is not None}
    path = tmp_path / "v.toml"
    path.write_text(fill(actuator_template("v"), values))
    r = run("actuators", "show", path, "--json")
    assert r.exit_code == 0, r.output
    from softlanding.model import load_actuator

    assert load_actuator(str(path)) == ref.__class__(**{**ref.as_dict(), "name": "v", "description": ""})


def test_missing_field_names_field_unit_and_command(tmp_path):
    ref = preset("thesis-table-3.1")
    values = {f: getattr(ref, f) for f in FIELD_INFO if FIELD_INFO[f].required and f != "m_mov"}
    path = tmp_path / "v.toml"
    path.write_text(fill(actuator_template("v"), values))
    r = run("simulate", "--actuator", path, "--voltage", "50")
    assert r.exit_code == 2
    line = r.output.strip()
    assert "\n" not in line and "m_mov [kg]" in line and "simulate" in line
    # a model group the command needs
    values["m_mov"] = ref.m_mov
    path.write_text(fill(actuator_template("v"), values))
    r = run("simulate", "--actuator", path, "--voltage", "50", "--model", "ja")
    assert r.exit_code == 2 and "M_sat [A/m]" in r.output and "simulate" in r.output, r.output


def test_update_keeps_other_fields_and_comments(tmp_path):
    path = tmp_path / "v.toml"
    text = fill(actuator_template("v"), {"m_mov": 2e-3, "z_min": 0.0, "z_max": 1e-3})
    text = text.replace("[source]", '# my own comment\n[source]\nm_mov = "weighed"', 1)
    path.write_text(text)
    update_actuator_file(
        path, {"k1": 100.0, "k2": 5e-3}, record=("gap", {"data": "g.csv", "nrmse": 0.01}), notes={"k1": "fitted"}
    )
    new = path.read_text()
    assert "# my own comment" in new and 'm_mov = "weighed"' in new
    assert new.count("# k1 [1/m]") == 1 and "#k1 =" not in new
    values, ident = read_actuator_table(path)
    assert values["k1"] == 100.0 and values["m_mov"] == 2e-3 and values["z_max"] == 1e-3
    assert ident["gap"]["data"] == "g.csv"
    # a second update changes the value in place, keeps the rest
    update_actuator_file(path, {"k1": 120.0}, record=("gap", {"data": "h.csv"}))
    values, ident = read_actuator_table(path)
    assert values["k1"] == 120.0 and values["k2"] == 5e-3 and ident["gap"] == {"data": "h.csv"}
    assert "# my own comment" in path.read_text()


def test_update_refuses_invalid_values_and_leaves_the_file(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text(fill(actuator_template("v"), {"z_min": 0.0, "z_max": 1e-3}))
    before = path.read_text()
    with pytest.raises(ParameterError, match="k1"):
        update_actuator_file(path, {"k1": -1.0})
    # a denominator of (2.30) that vanishes on the stroke
    with pytest.raises(ParameterError, match="denominator"):
        update_actuator_file(path, {"R_g0": 1e6, "dR_g0": 1e9, "k1": 1e6, "k2": 1e-4})
    assert path.read_text() == before


# ------------------------------------------------------------------ identify --out
import hashlib  # noqa: E402


from softlanding.identification.synthetic import (  # noqa: E402
    generate_core_record,
    generate_gap_table,
    write_gap_table_csv,
)
from softlanding.model import load_actuator  # noqa: E402
from softlanding.model.parameters import FK_FIELDS, JA_FIELDS  # noqa: E402
from softlanding.records import write_record  # noqa: E402

VALVE = preset("thesis-table-2.2")
GAP = ("R_g0", "dR_g0", "k1", "k2")


def _known_file(path, skip=()):
    """A filled-in template of the Table 2.2 valve without the fields in ``skip`` and without a core."""
    values = {
        f: getattr(VALVE, f)
        for f in FIELD_INFO
        if FIELD_INFO[f].group not in ("fk", "ja") and getattr(VALVE, f) is not None and f not in skip
    }
    text = fill(actuator_template("lab"), values).replace("[source]", "# kept comment\n[source]", 1)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def fk_record(tmp_path_factory):
    # a reduced Section 2.5.2 protocol (3 amplitudes) keeps the fit at seconds
    rec = generate_core_record(VALVE, "fk", seed=1, amplitudes=(2.0, 5.0, 9.0))
    return write_record(tmp_path_factory.mktemp("rec") / "fk.csv", rec)


def test_identify_gap_writes_fit_and_record(tmp_path):
    data = write_gap_table_csv(tmp_path / "gap.csv", generate_gap_table(seed=0))
    path = _known_file(tmp_path / "lab.toml", skip=GAP)
    r = run("identify", "gap", "--data", data, "--actuator", path, "--out", path, "--json")
    assert r.exit_code == 0, r.output
    import json

    out = json.loads(r.output)
    values, ident = read_actuator_table(path)
    for k in GAP:
        assert values[k] == out["parameters"][k]["value"]
        assert ident["gap"]["std"][k] == out["parameters"][k]["std"]
    g = ident["gap"]
    assert g["data"] == "gap.csv" and g["data_sha256"] == hashlib.sha256(open(data, "rb").read()).hexdigest()
    assert g["nrmse_reluctance"] == out["NRMSE_reluctance"] and g["converged"] is True
    text = path.read_text()
    assert "# kept comment" in text and "# k1 [1/m]" in text
    assert load_actuator(str(path)).k1 == values["k1"]  # complete now: loads


def test_identify_gap_refuses_a_table_of_another_stroke(tmp_path):
    data = write_gap_table_csv(tmp_path / "gap.csv", generate_gap_table(seed=0))  # 0 .. 0.9 mm
    path = _known_file(tmp_path / "lab.toml", skip=GAP + ("z_max",))
    path.write_text(path.read_text().replace("#z_max =", "z_max = 3e-3", 1))
    before = path.read_text()
    r = run("identify", "gap", "--data", data, "--actuator", path, "--out", path)
    assert r.exit_code == 2 and "stroke" in r.output and "nothing written" in r.output
    assert path.read_text() == before


def test_identify_core_fk_writes_converged_fit(tmp_path, fk_record):
    path = _known_file(tmp_path / "lab.toml")
    r = run("identify", "core", "--model", "fk", "--data", fk_record, "--actuator", path, "--out", path, "--starts", 1)
    assert r.exit_code == 0, r.output
    values, ident = read_actuator_table(path)
    entry = ident["core_fk"]
    for k in FK_FIELDS:
        truth = getattr(VALVE, k)
        assert abs(values[k] / truth - 1) < 0.05, (k, values[k], truth)
        assert entry["ci95_low"][k] <= truth <= entry["ci95_high"][k]
        assert entry["std"][k] > 0
    assert entry["data"] == "fk.csv" and entry["wnrmse_flux"] > 0
    assert "# kept comment" in path.read_text()
    a = load_actuator(str(path))
    assert a.has_fk and not a.has_ja and a.N == VALVE.N
    # the written file drives the simulator
    r = run("simulate", "--actuator", path, "--voltage", "20", "--t-end", "5e-3", "--json")
    assert r.exit_code == 0, r.output


def test_identify_core_refuses_unconverged_fit_and_other_valve(tmp_path, fk_record):
    path = _known_file(tmp_path / "lab.toml")
    before = path.read_text()
    r = run(
        "identify",
        "core",
        "--model",
        "fk",
        "--data",
        fk_record,
        "--actuator",
        path,
        "--out",
        path,
        "--starts",
        1,
        "--max-nfev",
        2,
    )
    assert r.exit_code == 2 and "no parameters reported" in r.output
    assert path.read_text() == before
    # a fit made with the Table 2.2 valve, written over a file of a valve with another coil
    other = _known_file(tmp_path / "other.toml", skip=("N",))
    other.write_text(other.read_text().replace("#N =", "N = 900.0", 1))
    before = other.read_text()
    r = run(
        "identify",
        "core",
        "--model",
        "fk",
        "--data",
        fk_record,
        "--actuator",
        "thesis-table-2.2",
        "--out",
        other,
        "--starts",
        1,
    )
    assert r.exit_code == 2 and "N = 900" in r.output and "not of that file's valve" in r.output
    assert other.read_text() == before


def test_identify_core_new_out_file_from_a_preset(tmp_path, fk_record):
    out = tmp_path / "new.toml"
    r = run(
        "identify",
        "core",
        "--model",
        "fk",
        "--data",
        fk_record,
        "--actuator",
        "thesis-table-2.2",
        "--out",
        out,
        "--starts",
        1,
    )
    assert r.exit_code == 0, r.output
    a = load_actuator(str(out))
    assert a.M_sat == VALVE.M_sat and a.l_c == VALVE.l_c  # the preset's other fields kept
    assert a.R_c0 != VALVE.R_c0 and abs(a.R_c0 / VALVE.R_c0 - 1) < 0.05


def test_identify_core_ja_needs_core_geometry(tmp_path, fk_record):
    path = _known_file(tmp_path / "lab.toml")
    r = run("identify", "core", "--model", "ja", "--data", fk_record, "--actuator", path, "--out", path)
    assert r.exit_code == 2 and "l_c [m]" in r.output and "identify core" in r.output
    assert set(JA_FIELDS) >= {"l_c", "A_c"}
