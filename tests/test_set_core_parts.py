"""Overrides of one field of a core part, ``core_parts.K.FIELD`` (K counted from 1): parsing, applying,
the library and the command line agreeing, the notes and the TOML round trip, every bad input, and
plain ``--set NAME=VALUE`` unchanged."""

from __future__ import annotations

import json
import re

import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.errors import ParameterError
from softlanding.model import ActuatorParameters, apply_overrides, parse_override, parse_overrides, preset
from softlanding.model.constants import MU0
from softlanding.model.parameters import CORE_PART_FIELD_INFO
from softlanding.sim import simulate

runner = CliRunner()
PART_FIELDS = tuple(CORE_PART_FIELD_INFO)


@pytest.fixture(scope="module")
def two_part():
    return preset("two-part-core-valve")


def _one_line_error(result) -> str:
    """The CLI's error line (exit code 2, one line ``error: ...``, no traceback)."""
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    return lines[0]


# ----------------------------------------------------------------------------- parsing
@pytest.mark.parametrize(
    "text, expected",
    [
        ("core_parts.2.mu_r=800", ("core_parts.2.mu_r", 800.0)),
        (" core_parts.1.B_sat = 1.5 ", ("core_parts.1.B_sat", 1.5)),
        ("core_parts.02.l_c=0.03", ("core_parts.2.l_c", 0.03)),  # the part number is normalised
        ("core_parts.8.alpha=0", ("core_parts.8.alpha", 0.0)),  # whether part 8 exists: checked on applying
    ],
)
def test_parse_part_override(text, expected):
    assert parse_override(text) == expected


def test_parse_overrides_keeps_plain_fields_as_before_and_refuses_a_part_field_twice():
    # an actuator field given twice keeps the last value, as before this change (dict(...) of the pairs)
    assert parse_overrides(["z_max=1e-3", "max_position=2e-3"]) == {"z_max": 2e-3}
    assert parse_overrides(None) == {} and parse_overrides([]) == {}
    with pytest.raises(ParameterError, match=r"core_parts\.2\.mu_r is given twice"):
        parse_overrides(["core_parts.2.mu_r=800", "core_parts.02.mu_r=900"])
    with pytest.raises(ParameterError, match="list"):
        parse_overrides("z_max=1e-3")


# ----------------------------------------------------------------------------- applying
def test_one_part_field_changes_and_nothing_else(two_part):
    new = two_part.with_overrides(**{"core_parts.2.mu_r": 800.0})
    yoke, old_yoke = new.core_parts[1], two_part.core_parts[1]
    assert yoke.mu_r == 800.0 and new.core_parts[0] == two_part.core_parts[0]
    assert {k: v for k, v in yoke.as_dict().items() if k != "mu_r"} == {
        k: v for k, v in old_yoke.as_dict().items() if k != "mu_r"
    }
    assert {k: v for k, v in new.as_dict().items() if k != "core_parts"} == {
        k: v for k, v in two_part.as_dict().items() if k != "core_parts"
    }
    # the part's derived constant (2.38) follows the new value: R_c0,i = l_ci / (mu0 mu_r A_ci)
    assert yoke.R_c0 == pytest.approx(old_yoke.l_c / (MU0 * 800.0 * old_yoke.A_c), rel=1e-15)
    assert yoke.R_c0 == pytest.approx(old_yoke.R_c0 * 1200.0 / 800.0, rel=1e-14)
    # the previous value is recorded the way overridden fields are
    assert new.notes["core_parts.2.mu_r"] == "overridden (was 1200)"
    assert "core_parts.2.mu_r" not in two_part.notes


def test_several_fields_of_parts_and_actuator_fields_in_one_call(two_part):
    new = two_part.with_overrides(
        z_max=1.0e-3, **{"core_parts.1.mu_r": 2500.0, "core_parts.1.B_sat": 1.7, "core_parts.2.l_c": 0.04}
    )
    assert new.z_max == 1.0e-3 and new.notes["z_max"].startswith("overridden (was 0.0009")
    assert (new.core_parts[0].mu_r, new.core_parts[0].B_sat, new.core_parts[1].l_c) == (2500.0, 1.7, 0.04)
    # the RAM-FK pair of a part may be removed together (the part keeps its RAM-JA constants) ...
    no_fk = [dict(p.as_dict(), mu_r=None, B_sat=None) for p in two_part.core_parts]
    gone = two_part.with_overrides(
        **{f"core_parts.{k}.{f}": None for k in (1, 2) for f in ("mu_r", "B_sat")},
    )
    assert not gone.has_fk and gone.has_ja and gone.notes["core_parts.1.B_sat"] == "overridden (was 1.6 T)"
    assert [p.as_dict() for p in gone.core_parts] == [{k: v for k, v in d.items() if v is not None} for d in no_fk]
    # ... but not from one part only (every part has the constants of a model)
    with pytest.raises(ParameterError, match=r"core_parts\[0\]\.mu_r is missing: part 1 has no RAM-FK .* part 2 has"):
        two_part.with_overrides(**{"core_parts.1.mu_r": None, "core_parts.1.B_sat": None})


def test_the_library_and_the_command_line_agree(two_part):
    texts = ["core_parts.2.mu_r=800", "k_eddy=1500", "core_parts.1.kappa=900"]
    lib = two_part.with_overrides(**{"core_parts.2.mu_r": 800.0, "k_eddy": 1500.0, "core_parts.1.kappa": 900.0})
    assert apply_overrides(two_part, texts) == lib
    assert apply_overrides(two_part, texts).notes == lib.notes
    r = runner.invoke(
        app, ["actuators", "show", "two-part-core-valve", "--json", *sum((["--set", t] for t in texts), [])]
    )
    assert r.exit_code == 0, r.output
    assert json.loads(r.output) == json.loads(json.dumps(lib.as_dict()))


def test_a_new_list_of_parts_drops_the_notes_on_the_old_parts(two_part):
    changed = two_part.with_overrides(**{"core_parts.2.mu_r": 800.0})
    again = changed.with_overrides(core_parts=two_part.core_parts)
    assert again == two_part and not any(k.startswith("core_parts.") for k in again.notes)
    with pytest.raises(ParameterError, match="not both"):
        two_part.with_overrides(core_parts=two_part.core_parts, **{"core_parts.2.mu_r": 800.0})


# ----------------------------------------------------------------------------- notes and TOML
def test_the_note_survives_the_toml_round_trip(two_part, tmp_path):
    new = apply_overrides(two_part, ["core_parts.2.mu_r=800"])
    path = new.to_toml(tmp_path / "valve.toml")
    assert '"core_parts.2.mu_r" = "overridden (was 1200)"' in path.read_text()
    again = ActuatorParameters.from_toml(path)
    assert again == new and again.notes == new.notes and again.core_parts[1].mu_r == 800.0
    # the saved file is an ordinary actuator file for every command
    r = runner.invoke(app, ["actuators", "show", str(path)])
    assert r.exit_code == 0 and "2 yoke:" in r.output and "mu_r = 800 -" in r.output, r.output


def test_a_bad_note_key_in_a_file_names_the_key(two_part, tmp_path):
    path = two_part.to_toml(tmp_path / "valve.toml")
    path.write_text(path.read_text() + '"core_parts.2.mur" = "measured"\n')
    with pytest.raises(ParameterError, match=r"\[source\].*core_parts\.2\.mur.*did you mean 'mu_r'"):
        ActuatorParameters.from_toml(path)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "actuator, override, needles",
    [
        # unknown part field: names it, suggests and lists the valid ones
        (
            "two-part-core-valve",
            "core_parts.2.mur=800",
            ("core_parts.2.mur", "did you mean 'mu_r'", "l_c [m], A_c [m^2], mu_r [-], B_sat [T]"),
        ),
        ("two-part-core-valve", "core_parts.1.name=3", ("core_parts.1.name", "unknown core-part field")),
        # part number out of range
        ("two-part-core-valve", "core_parts.3.mu_r=800", ("has 2 core parts", "1 plunger, 2 yoke", "from 1 to 2")),
        ("two-part-core-valve", "core_parts.0.mu_r=800", ("core_parts.0.mu_r", "numbered from 1")),
        # an actuator without core parts
        ("thesis-table-3.1", "core_parts.1.mu_r=800", ("core_parts.1.mu_r", "one-part core", "R_c0")),
        # a value the part's own validation refuses
        ("two-part-core-valve", "core_parts.2.mu_r=-800", ("core_parts.2.mu_r", "yoke", "must be > 0")),
        ("two-part-core-valve", "core_parts.1.c=1", ("core_parts.1.c", "plunger", "[0, 1)")),
        ("two-part-core-valve", "core_parts.2.mu_r=nan", ("core_parts.2.mu_r", "not finite")),
        ("two-part-core-valve", "core_parts.2.mu_r=", ("core_parts.2.mu_r", "no value")),
        ("two-part-core-valve", "core_parts.2.mu_r=soft", ("core_parts.2.mu_r", "not a number")),
        # malformed keys
        ("two-part-core-valve", "core_parts.x.mu_r=800", ("'core_parts.x.mu_r'", "core_parts.K.FIELD")),
        ("two-part-core-valve", "core_parts.2=800", ("'core_parts.2'", "core_parts.K.FIELD")),
        ("two-part-core-valve", "core_parts=800", ("'core_parts'", "core_parts.K.FIELD")),
        ("two-part-core-valve", "core_parts[1].mu_r=800", ("'core_parts[1].mu_r'", "counted from 1")),
        ("two-part-core-valve", "core_parts.2.mu_r.x=800", ("core_parts.K.FIELD",)),
        ("two-part-core-valve", "core_part.2.mu_r=800", ("core_parts.K.FIELD",)),
    ],
)
def test_bad_part_overrides_are_one_line_errors(actuator, override, needles):
    r = runner.invoke(app, ["actuators", "show", actuator, "--set", override])
    line = _one_line_error(r)
    for needle in needles:
        assert needle in line, line
    with pytest.raises(ParameterError) as lib:  # the library says the same
        apply_overrides(preset(actuator), [override])
    assert str(lib.value) in line


def test_the_same_part_field_twice_on_the_command_line():
    r = runner.invoke(
        app,
        [
            "actuators",
            "show",
            "two-part-core-valve",
            "--set",
            "core_parts.2.mu_r=8e2",
            "--set",
            "core_parts.2.mu_r=9e2",
        ],
    )
    assert "core_parts.2.mu_r is given twice" in _one_line_error(r)


#: characters of the keys users mistype
_KEY_CHARS = st.sampled_from(list("core_parts.0123456789[]-+ _xKFIELDmu_rBsatlAc")) | st.characters(codec="utf-8")


@settings(max_examples=150, deadline=None)
@given(suffix=st.text(_KEY_CHARS, max_size=16), value=st.sampled_from(["800", "1.5", "-1", "0", "x"]))
def test_random_core_part_keys_parse_or_fail_in_one_line(two_part, suffix, value):
    """Any key starting like core_parts either names an existing part's field or is refused with one
    ParameterError line naming core_parts (no other exception, no silently ignored key)."""
    text = f"core_parts{suffix}={value}"
    try:
        new = apply_overrides(two_part, [text])
    except ParameterError as exc:
        msg = str(exc)
        assert "\n" not in msg and "core_parts" in msg
        return
    key = text.partition("=")[0].strip()
    m = re.fullmatch(r"core_parts\.([0-9]+)\.(\w+)", key)
    assert m is not None and m.group(2) in PART_FIELDS, key
    k = int(m.group(1))
    assert 1 <= k <= 2 and getattr(new.core_parts[k - 1], m.group(2)) == float(value)


# ----------------------------------------------------------------------------- every call site
def test_every_command_helper_takes_part_overrides(two_part):
    from softlanding.cli import common, r2r, smc

    assert common._load("two-part-core-valve", ["core_parts.2.mu_r=800"]).core_parts[1].mu_r == 800.0
    # r2r and smc without --actuator use one-part valves: the part override is refused, naming it
    with pytest.raises(ParameterError, match=r"core_parts\.1\.mu_r: actuator .* one-part core"):
        r2r._actuator(None, ["core_parts.1.mu_r=800"], "current")
    with pytest.raises(ParameterError, match=r"core_parts\.1\.mu_r: actuator .* one-part core"):
        smc._actuator(None, ["core_parts.1.mu_r=800"])


def test_identify_core_reads_part_overrides_with_the_same_parser(tmp_path):
    """The core fit's own file path (an incomplete file may be filled in) parses --set like every
    command: plain fields as before, a part field refused on a one-part valve (the fit takes no parts)."""
    from softlanding.cli.identify import _core_actuator

    path = preset("thesis-table-2.2").to_toml(tmp_path / "valve.toml")
    assert _core_actuator(str(path), ["z_max=1e-3"], "fk").z_max == 1e-3
    with pytest.raises(ParameterError, match=r"core_parts\.1\.mu_r: actuator .* one-part core"):
        _core_actuator(str(path), ["core_parts.1.mu_r=800"], "fk")
    with pytest.raises(ParameterError, match=r"core_parts\.2\.mu_r is given twice"):
        _core_actuator(str(path), ["core_parts.2.mu_r=800", "core_parts.2.mu_r=900"], "fk")


# ----------------------------------------------------------------------------- simulation
def test_simulate_with_a_part_override_changes_the_contact(two_part):
    """A yoke of lower permeability adds reluctance in series (2.11): under the same voltage the flux,
    hence the force (2.19), builds more slowly, so the armature lands later and slower. The command
    line gives exactly what the library gives for the same override."""
    args = ["simulate", "--actuator", "two-part-core-valve", "--model", "fk", "--voltage", "50", "--json"]
    base = runner.invoke(app, args)
    soft = runner.invoke(app, [*args, "--set", "core_parts.2.mu_r=600"])
    assert base.exit_code == 0 and soft.exit_code == 0, soft.output
    c0, c1 = json.loads(base.output)["contacts"][0], json.loads(soft.output)["contacts"][0]
    assert c1["time"] > c0["time"] and abs(c1["velocity"]) < abs(c0["velocity"])
    assert abs(c1["velocity"] - c0["velocity"]) > 1e-2  # measured: 2.290 -> 2.218 m/s
    lib = simulate(two_part.with_overrides(**{"core_parts.2.mu_r": 600.0}), 50.0, model="fk")
    assert lib.contacts[0].velocity == c1["velocity"] and lib.contacts[0].time == c1["time"]


# ----------------------------------------------------------------------------- plain --set
def test_plain_set_behaves_as_before():
    valve = preset("thesis-table-3.1")
    r = runner.invoke(app, ["actuators", "show", "thesis-table-3.1", "--set", "z_max=1.4e-3", "--json"])
    assert r.exit_code == 0 and json.loads(r.output) == json.loads(
        json.dumps(valve.with_overrides(z_max=1.4e-3).as_dict())
    )
    # the earlier path of every call site: dict(parse_override(s) for s in overrides), then with_overrides
    texts = ["z_max=1.4e-3", "coil_resistance=52", "z_max=1.5e-3"]
    earlier = valve.with_overrides(**dict(parse_override(s) for s in texts))
    assert apply_overrides(valve, texts) == earlier and apply_overrides(valve, texts).notes == earlier.notes
    assert apply_overrides(valve, None) is valve and apply_overrides(valve, []) is valve
    r = runner.invoke(app, ["simulate", "--set", "z_min=2e-3", "--voltage", "50"])
    assert "z_min = 0.002 m must be smaller than z_max = 0.0016 m" in _one_line_error(r)
    r = runner.invoke(app, ["actuators", "show", "thesis-table-3.1", "--set", "zmax=1"])
    assert "unknown actuator parameter 'zmax'; did you mean 'z_max'?" in _one_line_error(r)
