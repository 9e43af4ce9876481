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

    assert load_actuator(str(path)) == ref.__class__(**{**ref.as_dict(), "name": "v",
                                                        "description": ""})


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
    text = text.replace("[source]", "# my own comment\n[source]\nm_mov = \"weighed\"", 1)
    path.write_text(text)
    update_actuator_file(path, {"k1": 100.0, "k2": 5e-3}, record=("gap", {"data": "g.csv", "nrmse": 0.01}),
                         notes={"k1": "fitted"})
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
