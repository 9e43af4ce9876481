"""The per-machine result cache (``softlanding._disk_cache``) and the smoother's tuned Q read back
from it: keyed by what the result depends on, damaged files treated as missing, read-only
locations skipped."""

import os

import pytest

from softlanding import _disk_cache as C


def test_key_names_file_and_depends_on_every_part(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    a = C.cache_file("kind", "name", [b"source", "1.0;"])
    assert a.parent == tmp_path / "softlanding" / "kind" and a.name.startswith("name-") and a.suffix == ".json"
    assert C.cache_file("kind", "name", [b"source", "1.0;"]) == a
    assert C.cache_file("kind", "name", [b"source", "1.1;"]) != a
    assert C.cache_file("kind", "name", [b"sourcf", "1.0;"]) != a


def test_round_trip_and_damaged_file(tmp_path):
    p = tmp_path / "k" / "r.json"
    assert C.read_json(p) is None
    data = {"Q": {"making": [1e-19, 2.5e-3, float("inf")]}, "n": 3}
    assert C.write_json(p, data) and C.read_json(p) == data
    assert not list(p.parent.glob("*.tmp"))  # written atomically, nothing left behind
    p.write_text("{not json")
    assert C.read_json(p) is None


def test_read_only_location_is_skipped(tmp_path):
    data = {"n": 1}
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("root writes into read-only folders")
        assert C.write_json(ro / "x" / "r.json", data) is False
    finally:
        os.chmod(ro, 0o700)


def test_source_stamp_follows_the_sources():
    s = C.source_stamp()
    assert len(s) == 16 and s == C.source_stamp()
    from softlanding.thesis.reproduce import code_stamp

    assert code_stamp() == s  # the report's cache and this one agree on what "the same code" is


def test_tuned_smoother_q_is_read_back(tmp_path, monkeypatch):
    """A stored tuning is returned as stored, without computing (the computation itself is tested in
    test_coil_learning.py); a damaged entry is not returned."""
    import softlanding.thesis.coil_learning as CL
    from softlanding.estimation import ProcessNoise
    from softlanding.thesis.chapter4 import current_setup

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(CL, "_Q_CACHE", {})
    setup = current_setup()
    key = CL._setup_key(setup, 2e-3, 0.0)
    path = C.cache_file("smoother-q", "tuned", [C.source_stamp(), ";", key])
    stored = {"making": [1e-12, 2e-6, 3e-9], "breaking": [4e-12, 5e-6, 6e-9]}
    C.write_json(path, {"Q": stored, "info": {"making": {"records": 7}}})

    def no_compute(*a, **k):
        raise AssertionError("computed instead of read back")

    monkeypatch.setattr(CL, "residual_q", no_compute)
    Q, info = CL.tune_smoother_q(setup)
    assert Q == {op: ProcessNoise(*v) for op, v in stored.items()} and info["making"]["records"] == 7
    # damaged: negative variance, so not returned (it would be computed afresh: not run here)
    monkeypatch.setattr(CL, "_Q_CACHE", {})
    C.write_json(path, {"Q": {"making": [-1.0, 0, 0], "breaking": [0, 0, 0]}, "info": {}})
    with pytest.raises(AssertionError, match="computed instead"):
        CL.tune_smoother_q(setup)
