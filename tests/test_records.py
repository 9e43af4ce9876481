"""The one record format (docs/records.md): CSV with unit headers, legacy plain-header CSV, HDF5,
the checks of each use, SimulationResult.to_record, and every writer read by every reader."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.errors import SoftlandingError
from softlanding.model import preset
from softlanding.records import (
    FIXED_POSITION_TOLERANCE,
    Record,
    RecordError,
    read_record,
    write_record,
)

runner = CliRunner()


def _estimation_like(n=300, Ts=2e-5):
    """A record with every column: at rest on z_max, one motion, at rest on z_min."""
    t = np.arange(n) * Ts
    q = np.full(n, 3)
    q[100:200] = 2
    q[200:] = 1
    rng = np.random.default_rng(0)
    z = np.where(q == 3, 1.4e-3, np.where(q == 1, 4e-4, np.linspace(1.4e-3, 4e-4, n)))
    return Record(
        time=t,
        voltage=rng.normal(10.0, 1.0, n),
        current=rng.normal(0.1, 0.01, n),
        position=z,
        contact=q,
        audio=rng.normal(0.0, 1.0, n),
        metadata={"description": "test, with = sign", "seed": 0},
        extra={"velocity": rng.normal(0.0, 0.1, n)},
    )


# ----------------------------------------------------------------------------- the format
@pytest.mark.parametrize("name", ["r.csv", "r.h5"])
def test_roundtrip_is_bit_identical(tmp_path, name):
    if name.endswith(".h5"):
        pytest.importorskip("h5py")
    rec = _estimation_like()
    back = read_record(write_record(tmp_path / name, rec))
    for c in ("time", "voltage", "current", "position", "contact", "audio"):
        np.testing.assert_array_equal(getattr(back, c), getattr(rec, c))
    np.testing.assert_array_equal(back.extra["velocity"], rec.extra["velocity"])
    assert back.extra_units == {"velocity": "m/s"}
    assert back.contact.dtype == np.int64
    assert back.metadata["description"] == "test, with = sign" and back.metadata["seed"] == 0
    assert back.source == str(tmp_path / name)


def test_csv_layout(tmp_path):
    rec = _estimation_like(n=5)
    text = write_record(tmp_path / "r.csv", rec).read_text().splitlines()
    assert text[:2] == ["# description = test, with = sign", "# seed = 0"]
    assert text[2] == "time [s],voltage [V],current [A],position [m],contact [-],audio [-],velocity [m/s]"
    assert text[3].split(",")[4] == "3"  # the contact state as a whole number


def test_units_are_converted_to_si(tmp_path):
    f = tmp_path / "u.csv"
    f.write_text(
        "# position = 0.0004\ntime [ms],voltage [mV],current [mA],position [mm]\n"
        "0,1000,250,0.4\n1,2000,500,0.4\n2,3000,750,0.4\n"
    )
    r = read_record(f)
    # exact products of the written numbers and the unit factors
    np.testing.assert_array_equal(r.time, [0.0, 1.0 * 1e-3, 2.0 * 1e-3])
    np.testing.assert_array_equal(r.voltage, [1000 * 1e-3, 2000 * 1e-3, 3000 * 1e-3])
    np.testing.assert_array_equal(r.current, [250 * 1e-3, 500 * 1e-3, 750 * 1e-3])
    assert r.require_fixed_position() == 4e-4
    assert r.metadata == {"position": 4e-4}


def test_legacy_plain_header_is_read(tmp_path):
    """The file 'estimate reference' wrote before this format: no units, SI, contact before position."""
    f = tmp_path / "legacy.csv"
    f.write_text(
        "time,voltage,current,contact,position\n0.0,0.028879386973114263,0.001292822279402786,3,0.0014\n"
        "2e-05,0.2022945731497145,0.0024641065819095884,3,0.0014\n"
        "4e-05,0.375,0.0036,2,0.00139\n"
    )
    r = read_record(f)
    assert r.time[1] == 2e-05 and r.voltage[0] == 0.028879386973114263 and r.current[2] == 0.0036
    np.testing.assert_array_equal(r.contact, [3, 3, 2])
    np.testing.assert_array_equal(r.position, [0.0014, 0.0014, 0.00139])
    # aliases of the legacy reader, extra columns kept as written
    f.write_text("t,u,i,q,z,temperature\n0,1,0.1,3,0.0014,21.5\n2e-5,1,0.1,3,0.0014,21.6\n")
    r = read_record(f)
    np.testing.assert_array_equal(r.voltage, [1.0, 1.0])
    assert r.extra_units == {"temperature": ""} and r.extra["temperature"][1] == 21.6


def test_extra_columns_are_tolerated_and_typos_are_not(tmp_path):
    f = tmp_path / "x.csv"
    f.write_text("time [s],voltage [V],current [A],flux [Wb],mode [-]\n0,1,0.1,1e-5,3\n1e-5,1,0.1,2e-5,2\n")
    r = read_record(f)
    np.testing.assert_array_equal(r.extra["flux"], [1e-5, 2e-5])
    assert r.extra_units == {"flux": "Wb", "mode": "-"} and r.position is None
    f.write_text("time [s],voltage [V],current [A],positon [mm]\n0,1,0.1,1\n1e-5,1,0.1,1\n")
    with pytest.raises(RecordError, match="column 'positon' is not a record column; did you mean 'position'"):
        read_record(f)


@pytest.mark.parametrize(
    "content, needle",
    [
        ("", "no header row"),
        ("# a = 1\n", "no header row"),
        ("time [s],voltage [V]\n0,1\n", r"column 'current \[A\]' is missing"),
        (
            "time [s],voltage [kV],current [A]\n0,1,1\n",
            "unit 'kV' of column 'voltage' is not supported; use one of V, mV",
        ),
        ("time,voltage [V],current [A]\n0,1,2\n", "column 'time' has no unit"),
        ("time [s],voltage [V],current [A],i [A]\n0,1,1,1\n", "column 'current' appears twice"),
        ("time [s],voltage [V],current [A]\n0,1,1\n1e-5,1\n", "line 3: 2 fields, the header has 3 columns"),
        ("time [s],voltage [V],current [A]\n0,1,1\n1e-5,1,x\n", "line 3: column 'current' has 'x', not a number"),
        (
            "time [s],voltage [V],current [A]\n0,1,1\n1e-5,nan,1\n",
            r"column 'voltage' has 1 non-finite .* row 1 \(t = 1e-05 s\)",
        ),
        ("time [s],voltage [V],current [A]\n0,1,1\n0,1,1\n", "'time' must increase strictly, but row 1"),
        ("time [s],voltage [V],current [A]\n0,1,1\n", "1 sample"),
        (
            "time [s],voltage [V],current [A],contact [-]\n0,1,1,1\n1e-5,1,1,1.5\n",
            "'contact' has the value 1.5 at row 1",
        ),
    ],
)
def test_bad_files_give_one_line(tmp_path, content, needle):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(RecordError, match=needle) as exc:
        read_record(f)
    assert "\n" not in str(exc.value) and str(exc.value).startswith(str(f))
    assert isinstance(exc.value, SoftlandingError) and isinstance(exc.value, ValueError)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(RecordError, match="unknown record format '.mat'"):
        read_record(tmp_path / "r.mat")
    with pytest.raises(FileNotFoundError):
        read_record(tmp_path / "missing.csv")


def test_hdf5_needs_units(tmp_path):
    h5py = pytest.importorskip("h5py")
    p = tmp_path / "r.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("time", data=np.arange(3) * 1e-3).attrs["units"] = "ms"
        f.create_dataset("voltage", data=np.ones(3)).attrs["units"] = "V"
        f.create_dataset("current", data=np.ones(3))
    with pytest.raises(RecordError, match="dataset '/current' has no 'units' attribute"):
        read_record(p)
    with h5py.File(p, "a") as f:
        f["current"].attrs["units"] = "mA"
        f.create_dataset("flux", data=np.zeros(3)).attrs["units"] = "Wb"
    r = read_record(p)
    np.testing.assert_array_equal(r.time, np.arange(3) * 1e-3 * 1e-3)
    np.testing.assert_array_equal(r.current, np.full(3, 1e-3))
    assert r.extra_units == {"flux": "Wb"}


# ----------------------------------------------------------------------------- checks of the uses
def test_fixed_position_checks():
    rec = _estimation_like()
    with pytest.raises(RecordError, match=r"column 'contact' is 2 \(motion\) at row 100 .*armature moves"):
        rec.require_fixed_position()
    n = 300
    t = np.arange(n) * 1e-5
    base = dict(time=t, voltage=np.ones(n), current=np.ones(n))
    assert Record(**base).require_fixed_position() is None
    assert Record(**base, contact=np.ones(n)).require_fixed_position() is None  # resting on z_min
    q = np.ones(n)
    q[150:] = 3
    with pytest.raises(RecordError, match="changes from 1 to 3 at row 150"):
        Record(**base, contact=q).require_fixed_position()
    z = np.full(n, 2e-4)
    assert Record(**base, position=z).require_fixed_position() == 2e-4
    z[70] += 2 * FIXED_POSITION_TOLERANCE
    with pytest.raises(RecordError, match="column 'position' is 0.000202 m at row 70 .* moves from 0.0002 m"):
        Record(**base, position=z).require_fixed_position()
    with pytest.raises(RecordError, match="differs from the metadata position 0.0003 m"):
        Record(**base, position=np.full(n, 2e-4), metadata={"position": 3e-4}).require_fixed_position()


def test_estimation_checks_and_motion_intervals():
    rec = _estimation_like()
    assert rec.validate_for_estimation() is rec
    assert rec.motion_intervals() == [("making", 100, 199)]
    short = Record(time=[0.0, 1e-5], voltage=[0.0, 0.0], current=[0.0, 0.0], contact=[3, 3])
    with pytest.raises(RecordError, match="only 2 samples; the estimator needs at least 3"):
        short.validate_for_estimation()
    # identification is more tolerant of the spacing (0.1 %), estimation is not (1e-6)
    t = np.arange(300) * 1e-5
    t[150:] += 1e-9
    r = Record(time=t, voltage=np.zeros(300), current=np.zeros(300), contact=np.full(300, 3))
    r.validate_for_identification()
    with pytest.raises(RecordError, match="not sampled at a constant period.*rows 149 and 150"):
        r.validate_for_estimation()


# ----------------------------------------------------------------------------- SimulationResult.to_record
@pytest.fixture(scope="module")
def making():
    from softlanding.sim import simulate

    return simulate(
        preset("thesis-table-3.1").with_overrides(z_max=1.4e-3), 50.0, model="fk", operation="making", t_end=8e-3
    )


def test_to_record_samples_the_trajectory(making):
    res = making
    Ts = 1e-5
    rec = res.to_record(Ts)
    np.testing.assert_array_equal(rec.time, np.arange(801) * Ts)
    assert rec.columns() == [
        "time",
        "voltage",
        "current",
        "position",
        "contact",
        "velocity",
        "flux",
        "core_mmf",
        "mode",
    ]
    # between the integrator's points: linear interpolation, checked against np.interp away from the
    # duplicated (event) times
    dup = res.time[1:][np.diff(res.time) == 0]
    far = np.array([np.all(np.abs(t - dup) > 2e-9) for t in rec.time])
    for name, col in (("position", rec.position), ("current", rec.current), ("flux", rec.extra["flux"])):
        ref = np.interp(rec.time[far], res.time, getattr(res, name))
        np.testing.assert_allclose(col[far], ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    # contact state from the mechanical mode: 3 before the departure, 2 in flight, 1 after the landing
    a = preset("thesis-table-3.1")
    z = rec.position
    landing = res.contacts[0].time
    assert res.contacts[0].position == a.z_min
    q = rec.contact
    assert np.all(q[rec.time < landing - Ts][z[rec.time < landing - Ts] < 1.4e-3 - 1e-12] == 2)
    assert np.all(q[z == 1.4e-3][:10] == 3) and q[0] == 3
    after = rec.time > res.contacts[-1].time
    assert np.all(q[after] == 1) and np.all(z[after] == a.z_min)
    np.testing.assert_array_equal(q, (rec.extra["mode"] - 1) % 3 + 1)
    assert rec.metadata["operation"] == "making" and rec.metadata["sample_period"] == Ts
    rec.validate_for_estimation()
    with pytest.raises(SoftlandingError, match="sample_period"):
        res.to_record(0.0)


def test_to_record_of_a_fixed_armature():
    from softlanding.sim import simulate

    a = preset("thesis-table-2.2")
    res = simulate(a, 5.0, model="fk", t_end=5e-3, initial_state=[a.z_min, 0.0, 0.0, 0.0], fixed_position=True)
    rec = res.to_record()
    assert rec.contact is None and rec.metadata["position"] == a.z_min
    assert rec.require_fixed_position() == a.z_min


# ----------------------------------------------------------------------------- writers x readers (CLI)
@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The record of every command that writes one, and a file in the legacy format."""
    d = tmp_path_factory.mktemp("records")
    files = {
        "simulate": d / "sim.csv",
        "reference": d / "ref.csv",
        "reference-h5": d / "ref.h5",
        "synthetic": d / "syn.csv",
        "legacy": d / "legacy.csv",
    }
    cmds = {
        "simulate": [
            "simulate",
            "--set",
            "z_max=1.4e-3",
            "--voltage",
            "50",
            "--t-end",
            "0.008",
            "--csv",
            str(files["simulate"]),
        ],
        "reference": ["estimate", "reference", "--out", str(files["reference"])],
        "synthetic": ["identify", "synthetic", "--out", str(files["synthetic"]), "--model", "fk"],
    }
    if _have_h5py():
        cmds["reference-h5"] = ["estimate", "reference", "--out", str(files["reference-h5"])]
    else:  # pragma: no cover - depends on the environment
        del files["reference-h5"]
    for key, args in cmds.items():
        r = runner.invoke(app, args)
        assert r.exit_code == 0, (key, r.output)
    # the plain-header format that 'estimate reference' wrote before (values of the same record)
    ref = read_record(files["reference"])
    lines = ["time,voltage,current,contact,position"]
    lines += [
        f"{t!r},{v!r},{i!r},{q},{z!r}"
        for t, v, i, q, z in zip(
            ref.time.tolist(), ref.voltage.tolist(), ref.current.tolist(), ref.contact.tolist(), ref.position.tolist()
        )
    ]
    files["legacy"].write_text("\n".join(lines) + "\n")
    return files


def _have_h5py():
    try:
        import h5py  # noqa: F401
    except ImportError:  # pragma: no cover
        return False
    return True


MOVES = "the armature moves, but a core fit needs the armature held at one position"
#: (writer, reader) -> None if the reader uses the record, else the one-line reason it refuses it
MATRIX = {
    ("simulate", "identify core"): MOVES,
    ("simulate", "identify flux"): "the record has no steps of the applied voltage",
    ("simulate", "estimate run"): None,
    ("reference", "identify core"): MOVES,
    # a noiseless 0 V stretch was once taken as a clipped channel: a channel resting at 0 is not clipped
    ("reference", "identify flux"): None,
    ("reference", "estimate run"): None,
    ("reference-h5", "identify core"): MOVES,
    ("reference-h5", "estimate run"): None,
    ("legacy", "identify core"): MOVES,
    ("legacy", "identify flux"): None,
    ("legacy", "estimate run"): None,
    ("synthetic", "identify core"): None,
    ("synthetic", "identify flux"): None,
    ("synthetic", "estimate run"): "column 'contact' is missing; the estimator needs the contact state",
}
READER_ARGS = {
    "identify core": ["identify", "core", "--model", "fk", "--starts", "1", "--json"],
    "identify flux": ["identify", "flux", "--json"],
    "estimate run": ["estimate", "run", "--no-plot", "--json"],
}


@pytest.mark.parametrize("writer, reader", sorted(MATRIX))
def test_every_writer_is_read_by_every_reader(written, tmp_path, writer, reader):
    if writer not in written:  # pragma: no cover - no h5py
        pytest.skip("h5py is not installed")
    args = READER_ARGS[reader] + ["--data", str(written[writer])]
    if reader == "estimate run":
        args += ["--out", str(tmp_path / "est.csv")]
        if writer == "simulate":
            args += ["--actuator", "thesis-table-3.1", "--set", "z_max=1.4e-3"]
    r = runner.invoke(app, args)
    reason = MATRIX[(writer, reader)]
    if reason is None:
        assert r.exit_code == 0, r.output
        out = json.loads(r.output)
        if reader == "estimate run":
            assert all(m["nrmse_position"] < 0.05 for m in out["nrmse"])  # every record has the true position
        elif reader == "identify core":
            assert out["converged"]
    else:
        assert r.exit_code == 2, r.output
        lines = r.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and reason in lines[0], r.output


def test_estimates_of_the_legacy_and_the_new_file_are_identical(written, tmp_path):
    outs = []
    for key in ("legacy", "reference"):
        out = tmp_path / f"{key}_est.csv"
        r = runner.invoke(app, ["estimate", "run", "--data", str(written[key]), "--out", str(out), "--no-plot"])
        assert r.exit_code == 0, r.output
        outs.append(out.read_text())
    assert outs[0] == outs[1]


# ---------------------------------------------------------- acquisition checks for every use
@pytest.fixture(scope="module")
def estimation_record():
    from softlanding.thesis import chapter6 as C6

    return C6.reference_cycle().record(rng=0)


def test_estimation_refuses_a_clipped_current(estimation_record, tmp_path):
    """`estimate run` accepted a current clipped at 80 % (position NRMSE 0.0066 -> 0.055, exit 0)."""
    import dataclasses

    from typer.testing import CliRunner

    from softlanding.cli import app

    r = estimation_record
    clipped = dataclasses.replace(r, current=np.minimum(r.current, 0.8 * r.current.max()))
    with pytest.raises(
        RecordError,
        match="column 'current' is stuck at its extreme value .* the channel looks "
        "clipped, which the estimator cannot use",
    ):
        clipped.validate_for_estimation()
    path = tmp_path / "clipped.csv"
    write_record(path, clipped)
    res = CliRunner().invoke(app, ["estimate", "run", "--data", str(path), "--no-plot"])
    assert res.exit_code == 2 and "clipped" in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clipped.csv"]  # nothing written


def test_estimation_names_the_sampling_rate_it_needs(estimation_record):
    """A 2 kHz record used to end in "filter diverged ... check parameters"."""
    with pytest.raises(
        RecordError,
        match=r"the sampling rate 2000 Hz is too low for the dynamics \(the estimator\)"
        r".*sample at 1e\+04 Hz or faster",
    ):
        estimation_record.decimate(25).validate_for_estimation()
    estimation_record.validate_for_estimation()  # the 50 kHz original passes


@pytest.mark.parametrize("damage", ["truncated", "garbage", "text-dataset"])
def test_damaged_hdf5_record_is_one_line(tmp_path, damage):
    """A corrupt or truncated .h5 record ended in an h5py traceback."""
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "r.h5"
    write_record(path, _estimation_like())
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:3000])
    elif damage == "garbage":
        path.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 500)
    else:
        with h5py.File(path, "a") as f:
            del f["current"]
            f.create_dataset("current", data=np.array([b"a"] * 300))
            f["current"].attrs["units"] = "A"
    with pytest.raises(RecordError, match="not a readable HDF5 record") as info:
        read_record(path)
    assert "\n" not in str(info.value)
    r = runner.invoke(app, ["estimate", "run", "--data", str(path), "--no-plot"])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1 and "HDF5" in r.output
