"""The on-disk cache of the identifiability ranks: computed once, read back, recomputed when broken."""

import softlanding.identification.identifiability as ID


def test_rank_is_computed_once_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calls = []
    real = ID.fk_identifiability

    def counting(form):
        calls.append(form)
        return real(form)

    monkeypatch.setattr(ID, "fk_identifiability", counting)
    a = ID.identifiability("fk", "reduced")
    b = ID.identifiability("fk", "reduced")
    assert calls == ["reduced"]
    assert a == b and a.full_rank and a.rank == 6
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
