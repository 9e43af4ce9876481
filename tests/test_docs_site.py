"""The built documentation site in headless Chromium: every page loads, no broken internal link or image.

The site is built by ``make docs`` (``.ci/run`` builds it before the tests); without a build these
tests are skipped. ``SOFTLANDING_DOCS_HTML`` names another build folder. One Chromium process
loads every page of the site, one after the other, in a frame of a checker page, and reports per
page its title, the ids of its elements, the targets of its links and the images that did not
decode; the links are then checked here: every internal link points at a file of the build, and a
link with a fragment at an element of that page.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = Path(os.environ.get("SOFTLANDING_DOCS_HTML", ROOT / "docs" / "_build" / "html")).resolve()
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")

pytestmark = [
    pytest.mark.skipif(not (SITE / "index.html").exists(), reason=f"no documentation build in {SITE} (make docs)"),
    pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (.ci/run installs it)"),
]

CHECKER = """<!doctype html><html><head><meta charset="utf-8"><title>site check</title></head><body>
<iframe id="frame" style="width:1280px;height:8000px"></iframe><pre id="result"></pre>
<script>
const pages = %s;
const out = {};
const frame = document.getElementById("frame");
let i = 0;
function finish() {
  const r = document.getElementById("result");
  r.textContent = JSON.stringify(out);
  r.setAttribute("data-done", "1");
}
function next() {
  if (i >= pages.length) { finish(); return; }
  const url = pages[i++];
  let waited = 0;
  frame.onload = () => {
    const d = frame.contentDocument;
    if (!d) { out[url] = {error: "no document"}; next(); return; }
    const images = [...d.images];
    images.forEach(im => { im.loading = "eager"; });
    const check = () => {
      if (!images.every(im => im.complete) && waited < 5000) { waited += 20; setTimeout(check, 20); return; }
      out[url] = {
        title: d.title,
        main: !!d.querySelector("main, article, .bd-article"),
        ids: [...d.querySelectorAll("[id]")].map(e => e.id).concat([...d.querySelectorAll("a[name]")].map(e => e.name)),
        links: [...d.querySelectorAll("a[href]")].map(a => a.href),
        images: images.length,
        bad_images: images.filter(im => !(im.complete && im.naturalWidth > 0)).map(im => im.src),
      };
      next();
    };
    check();
  };
  frame.src = url;
}
next();
</script></body></html>
"""


def _page_url(path: Path) -> str:
    return path.resolve().as_uri()


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pages = sorted(p for p in SITE.rglob("*.html") if "_static" not in p.relative_to(SITE).parts)
    urls = [_page_url(p) for p in pages]
    checker = tmp_path_factory.mktemp("site-check") / "check.html"
    checker.write_text(CHECKER % json.dumps(urls), encoding="utf-8")
    cmd = [
        CHROMIUM,
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--allow-file-access-from-files",
        "--virtual-time-budget=600000",
        "--dump-dom",
        checker.as_uri(),
    ]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=600).stdout
    m = re.search(r'<pre id="result" data-done="1">(.*?)</pre>', dom, flags=re.S)
    assert m, "the site checker did not finish (Chromium output: " + dom[-300:] + ")"
    import html

    return {"pages": pages, "report": json.loads(html.unescape(m.group(1)))}


def test_every_page_loads(site):
    report = site["report"]
    missing = [str(p.relative_to(SITE)) for p in site["pages"] if _page_url(p) not in report]
    assert not missing, f"pages the checker did not load: {missing[:10]}"
    failed = [url for url, r in report.items() if "error" in r or not r["title"]]
    assert not failed, f"pages without a document or a title: {failed[:10]}"
    empty = [url for url, r in report.items() if not r["main"]]
    assert not empty, f"pages without a main content element: {empty[:10]}"
    assert len(report) > 100  # the user guide, the gallery and the API reference


def test_no_broken_image(site):
    bad = {url: r["bad_images"] for url, r in site["report"].items() if r.get("bad_images")}
    assert not bad, f"images that did not decode: {dict(list(bad.items())[:5])}"
    assert sum(r["images"] for r in site["report"].values()) >= 8  # the gallery's figures at least


def test_no_broken_internal_link(site):
    report = site["report"]
    root = SITE.as_uri()
    broken = []
    for url, r in report.items():
        for link in r["links"]:
            if not link.startswith(root):
                continue  # another site (the theme's links) or a mail address
            parts = urlsplit(link)
            target = Path(unquote(parts.path))
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{url} -> {link} (no such file)")
                continue
            fragment = unquote(parts.fragment)
            page = report.get(_page_url(target))
            if fragment and page is not None and fragment not in page["ids"]:
                broken.append(f"{url} -> {link} (no element with this id)")
    assert not broken, "\n".join(broken[:20])


def test_the_site_holds_the_gallery_and_the_reference(site):
    titles = {Path(urlsplit(u).path).relative_to(SITE).as_posix(): r["title"] for u, r in site["report"].items()}
    gallery = [k for k in titles if k.startswith("gallery/plot_")]
    assert len(gallery) >= 8, gallery
    for name in ("softlanding.sim.simulate", "softlanding.records.Record", "softlanding.control.SlidingModeController"):
        assert any(k.endswith(f"generated/{name}.html") for k in titles), name
