"""The built documentation site: every page parses with a title and a main element, no broken internal
link or image; rendered in headless Chromium, the pages load and their images decode.

The site is built by ``make docs`` (``.ci/run`` builds it before the tests); without a build these
tests are skipped. ``SOFTLANDING_DOCS_HTML`` names another build folder. Every page's HTML is read
here (title, ids, links, images). One Chromium process loads, one after the other in a frame of a
checker page, every hand-written page (the user guide, the gallery, the API indexes) and every
:data:`SAMPLE_EVERY`-th page of the generated API reference (one autosummary template makes them all;
Chromium spends ~0.25 s on a page, so rendering all of them took 140 s of the suite), and reports per
page its title, the ids of its elements, the targets of its links and the images that did not decode.
The links are then checked on every page: every internal link points at a file of the build, and a
link with a fragment at an element of that page.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urljoin, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = Path(os.environ.get("SOFTLANDING_DOCS_HTML", ROOT / "docs" / "_build" / "html")).resolve()
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
#: Every how many pages of the generated API reference (api/generated, api/modules) Chromium renders.
SAMPLE_EVERY = 6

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


class _Page(HTMLParser):
    """What the checker page reports, read from a page's HTML (links resolved against its URL)."""

    def __init__(self, url: str):
        super().__init__(convert_charrefs=True)
        self.url, self.in_title = url, False
        self.out = {"title": "", "main": False, "ids": [], "links": [], "images": 0, "image_files": []}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.out["ids"].append(a["id"])
        if tag == "a" and a.get("name"):
            self.out["ids"].append(a["name"])
        if tag == "a" and a.get("href") is not None:
            self.out["links"].append(urljoin(self.url, a["href"]))
        if tag in ("main", "article") or "bd-article" in (a.get("class") or "").split():
            self.out["main"] = True
        if tag == "img":
            self.out["images"] += 1
            self.out["image_files"].append(urljoin(self.url, a.get("src") or ""))
        self.in_title = self.in_title or tag == "title"

    def handle_endtag(self, tag):
        self.in_title = self.in_title and tag != "title"

    def handle_data(self, data):
        if self.in_title:
            self.out["title"] += data


def _read_page(path: Path) -> dict:
    parser = _Page(_page_url(path))
    parser.feed(path.read_text(encoding="utf-8"))
    return parser.out


def _rendered(pages) -> list:
    """The pages Chromium loads: all but the generated API reference, and every SAMPLE_EVERY-th of that."""
    generated = [p for p in pages if p.relative_to(SITE).parts[:2] in (("api", "generated"), ("api", "modules"))]
    keep = set(generated[::SAMPLE_EVERY])
    return [p for p in pages if p not in generated or p in keep]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pages = sorted(p for p in SITE.rglob("*.html") if "_static" not in p.relative_to(SITE).parts)
    static = {_page_url(p): _read_page(p) for p in pages}
    rendered = _rendered(pages)
    urls = [_page_url(p) for p in rendered]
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
    browser = json.loads(html.unescape(m.group(1)))
    # the rendered page where there is one (the theme's scripts add elements), the HTML elsewhere
    report = {url: browser.get(url, static[url]) for url in static}
    return {"pages": pages, "rendered": rendered, "browser": browser, "static": static, "report": report}


def test_every_page_loads(site):
    browser = site["browser"]
    missing = [str(p.relative_to(SITE)) for p in site["rendered"] if _page_url(p) not in browser]
    assert not missing, f"pages the checker did not load: {missing[:10]}"
    failed = [url for url, r in browser.items() if "error" in r or not r["title"]]
    assert not failed, f"pages without a document or a title: {failed[:10]}"
    empty = [url for url, r in browser.items() if not r["main"]]
    assert not empty, f"pages without a main content element: {empty[:10]}"
    assert len(browser) > 60  # the user guide, the gallery, the API indexes and the sample
    guide = [p for p in site["pages"] if p.relative_to(SITE).parts[0] != "api"]
    assert all(_page_url(p) in browser for p in guide)  # every hand-written page is rendered
    # and every page of the build, rendered or not, has a title and a main element in its HTML
    untitled = [url for url, r in site["static"].items() if not r["title"].strip() or not r["main"]]
    assert not untitled, f"pages without a title or a main element: {untitled[:10]}"
    assert len(site["static"]) > 100


def test_no_broken_image(site):
    bad = {url: r["bad_images"] for url, r in site["browser"].items() if r.get("bad_images")}
    assert not bad, f"images that did not decode: {dict(list(bad.items())[:5])}"
    assert sum(r["images"] for r in site["browser"].values()) >= 8  # the gallery's figures at least
    root = SITE.as_uri()
    missing = [
        f"{url} -> {src}"
        for url, r in site["static"].items()
        for src in r["image_files"]
        if src.startswith(root) and not Path(unquote(urlsplit(src).path)).is_file()
    ]
    assert not missing, f"images whose file is not in the build: {missing[:5]}"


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
