"""References between the sources and docs/thesis-corrections.md stay valid.

The repository does not carry the thesis text nor any private list of its faults, so nothing may
point at them; the corrections the code applies are documented in docs/thesis-corrections.md and
cited by anchor. These tests keep it so: no file names the old list or the thesis' source file,
every cited anchor exists, and every test, code name and file the document names exists.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORRECTIONS = ROOT / "docs" / "thesis-corrections.md"
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".json", ".yaml", ".yml", ".rst", ".csv"}
#: Names of files that users of the repository do not have; this file spells them to search for them.
FORBIDDEN = ("errata", "soft-landing-thesis")
#: Lines allowed to contain a forbidden word: historical text that is not a reference to a file.
ALLOWED = ('LEGACY_DESCRIPTION_TERM = ("docs/thesis-corrections.md", "ERRATA")  # 0.1 wording, for fingerprints only',)


def _text_files():
    files = [ROOT / "README.md", ROOT / "Makefile", ROOT / "pyproject.toml"]
    for folder in ("src", "tests", "docs", "benchmarks"):
        files += [
            p
            for p in sorted((ROOT / folder).rglob("*"))
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts
        ]
    return [p for p in files if p.exists() and p.resolve() != Path(__file__).resolve()]


def _anchors(md: str) -> set[str]:
    """Explicit ``<a id="...">`` anchors and the GitHub slugs of the headings of a Markdown text."""
    ids = set(re.findall(r'<a id="([^"]+)"></a>', md))
    for heading in re.findall(r"^#{1,6} (.+)$", md, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        ids.add(slug)
    return ids


def test_no_file_refers_to_files_users_do_not_have():
    hits = []
    for path in _text_files():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            low = line.lower()
            if line.strip() in ALLOWED:
                continue
            hits += [f"{path.relative_to(ROOT)}:{n}: {line.strip()[:80]}" for word in FORBIDDEN if word in low]
    assert not hits, "\n".join(hits)


def test_every_cited_correction_anchor_exists():
    anchors = _anchors(CORRECTIONS.read_text(encoding="utf-8"))
    cited = {}
    for path in _text_files():
        for anchor in re.findall(r"thesis-corrections\.md#([A-Za-z0-9_\-]+)", path.read_text(encoding="utf-8")):
            cited.setdefault(anchor, path.relative_to(ROOT))
    assert cited, "no source cites docs/thesis-corrections.md"
    missing = {a: str(p) for a, p in cited.items() if a not in anchors}
    assert not missing, missing


def test_anchors_are_unique_and_every_entry_is_complete():
    text = CORRECTIONS.read_text(encoding="utf-8")
    ids = re.findall(r'<a id="([^"]+)"></a>', text)
    assert len(ids) == len(set(ids)) and len(ids) >= 30
    entries = re.split(r'<a id="[^"]+"></a>', text)[1:]
    for anchor, entry in zip(ids, entries):
        entry = entry.split("\n## ")[0]
        assert anchor.startswith("c-"), anchor
        for part in (
            "**Printed:**",
            "**Why:**" if "**Measured:**" not in entry else "**Measured:**",
            "**Evidence:**",
            "**Code:**",
        ):
            assert part in entry, (anchor, part)
        assert "**Used:**" in entry, anchor


def test_markdown_links_between_pages_resolve():
    pages = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
    bad = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        for target, fragment in re.findall(r"\]\(([^)\s#]*\.md|)#([^)\s]+)\)", text):
            dest = page if not target else (page.parent / target).resolve()
            if not dest.exists() or fragment not in _anchors(dest.read_text(encoding="utf-8")):
                bad.append(f"{page.relative_to(ROOT)}: ({target}#{fragment})")
        for target in re.findall(r"\]\(([^)\s#:]+\.md)\)", text):
            if not (page.parent / target).exists():
                bad.append(f"{page.relative_to(ROOT)}: ({target})")
    assert not bad, bad


def test_tests_named_in_the_corrections_exist():
    text = CORRECTIONS.read_text(encoding="utf-8")
    named = set(re.findall(r"(tests/[\w/]+\.py)::(\w+)", text))
    assert len(named) >= 30
    missing = [
        f"{f}::{t}"
        for f, t in sorted(named)
        if not (ROOT / f).exists() or not re.search(rf"^def {t}\(", (ROOT / f).read_text(encoding="utf-8"), re.M)
    ]
    assert not missing, missing


def _resolve(dotted: str):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_code_and_files_named_in_the_corrections_exist():
    text = CORRECTIONS.read_text(encoding="utf-8")
    names = sorted(set(re.findall(r"`(softlanding(?:\.\w+)+)`", text)))
    assert len(names) >= 30
    bad = []
    for name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError) as e:
            bad.append(f"{name}: {e}")
    files = set(re.findall(r"`((?:src|docs|tests)/[\w./\-]+)`", text))
    bad += [f for f in sorted(files) if not (ROOT / f).exists()]
    assert not bad, bad


@pytest.mark.parametrize(
    "name, fingerprint",
    [
        ("thesis-table-2.2", "6653ca1913b521a905fae63d6e98b6fa9481791a4e8386eab047814f549f2af9"),
        ("thesis-table-3.1", "4479f0de771e0883d714aad647ccce7b64efa48735e5ed8cad349883f84a778b"),
        ("thesis-table-6.1", "dcf4e70ac7d2865ffb3088366e212471021ba1c956bb8c5b5c974d163991caff"),
        ("thesis-table-B.1", "4ba57d7ed5481d70fe7c87e8055c0c313865e065be60b6bac9f6f996c2de65e8"),
    ],
)
def test_preset_descriptions_keep_their_study_fingerprints(name, fingerprint):
    """The preset descriptions now cite docs/thesis-corrections.md; the fingerprints of Monte Carlo
    studies on them are those computed before that change (pinned here), so stores written
    earlier resume (softlanding.sim.montecarlo.LEGACY_DESCRIPTION_TERM)."""
    from softlanding.model import preset
    from softlanding.sim.montecarlo import commutation_task, study_fingerprint

    a = preset(name)
    assert "thesis-corrections.md" in a.description
    assert study_fingerprint(commutation_task, 7, 100, {"actuator": a, "sigma_p": 0.01}) == fingerprint
