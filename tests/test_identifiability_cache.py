"""The on-disk cache of the identifiability ranks: computed once, read back, recomputed when broken."""

import softlanding.identification.identifiability as ID


def test_rank_is_computed_once_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calls = []
    # the rank computation itself is tested in test_chapter2.py; here a stand-in result (the cache
    # must give back exactly what was computed)
    fixed = ID.IdentifiabilityResult("fk", "reduced", ["lambda", "R"], 5, 2, True, [1.0, 0.1234567890123456789])

    def counting(form):
        calls.append(form)
        return fixed

    monkeypatch.setattr(ID, "fk_identifiability", counting)
    a = ID.identifiability("fk", "reduced")
    b = ID.identifiability("fk", "reduced")
    assert calls == ["reduced"]
    assert a == b == fixed
    files = list((tmp_path / "softlanding" / "identifiability").glob("fk-reduced-*.json"))
    assert len(files) == 1
    # a damaged file is recomputed and replaced
    files[0].write_text("{not json")
    c = ID.identifiability("fk", "reduced")
    assert calls == ["reduced", "reduced"] and c == a
    assert ID.identifiability("fk", "reduced") == a and len(calls) == 2
    # without the cache: always computed
    ID.identifiability("fk", "reduced", cache=False)
    assert len(calls) == 3
