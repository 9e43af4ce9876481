"""Sphinx configuration of the softlanding documentation site (``make docs``).

The user guide is the Markdown pages of this folder (read through MyST), the API reference is
generated from the public API (``softlanding.__all__`` and the ``__all__`` of every subpackage, see
:func:`write_api_pages`), and the example gallery (``examples/gallery``) is run at build time by
sphinx-gallery. The build is meant to pass with ``-W`` (warnings are errors) and ``-n`` (every
cross-reference inside the project must resolve).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(DOCS))  # sg_scraper
os.environ.setdefault("MPLBACKEND", "Agg")

import softlanding  # noqa: E402  (after the path above, for a build from a plain checkout)

project = "softlanding"
author = "softlanding contributors"
copyright = "softlanding contributors, MIT license"
release = softlanding.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

root_doc = "index"
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = [
    "_build",
    "api/generated/*.examples",
    "gallery/*.md5",
    "gallery/*.py",
    "gallery/*.ipynb",
    "gallery/*.zip",
    "gallery/sg_execution_times.rst",
    "sg_execution_times.rst",
]
templates_path = ["_templates"]
nitpicky = True
html_theme = "pydata_sphinx_theme"
html_title = f"softlanding {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False
html_static_path: list[str] = []

# ---------------------------------------------------------------------------------------- MyST
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 4
#: the pages are also read on the repository's web view; these links point at files there
myst_url_schemes = ["http", "https", "mailto"]

# ------------------------------------------------------------------------------ autodoc, numpydoc
autodoc_typehints = "none"  # the types are in the numpydoc "Parameters" sections
autosummary_generate = True
autosummary_imported_members = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# every documented object has a docstring (numpydoc's GL08; a warning, so an error under -W)
numpydoc_validation_checks = {"GL08"}

#: References outside the project are not checked (the site is built without network access, so
#: there is no intersphinx inventory of numpy, scipy or the standard library to check them against).
#: Everything under ``softlanding`` must resolve.
nitpick_ignore_regex = [
    (r"py:.*", r"(?!softlanding\b).*"),
]

# ------------------------------------------------------------------------------- sphinx-gallery
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples" / "gallery"),
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "plot_gallery": "True",
    "matplotlib_animations": False,
    "image_scrapers": ("sg_scraper",),
}

# ---------------------------------------------------------------------------------- API reference
#: the subpackages documented in the API reference, in the order of the layers (lowest first)
API_PACKAGES = [
    "softlanding",
    "softlanding.model",
    "softlanding.records",
    "softlanding.sim",
    "softlanding.design",
    "softlanding.control",
    "softlanding.estimation",
    "softlanding.identification",
    "softlanding.plotting",
    "softlanding.thesis",
]


def _kind(obj) -> str:
    import inspect
    import types

    if isinstance(obj, types.ModuleType):
        return "module"
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def _public(name: str) -> dict[str, object]:
    """The names of ``__all__`` of the package ``name`` and their objects (submodules included)."""
    module = importlib.import_module(name)
    out = {}
    for n in getattr(module, "__all__", []):
        if n.startswith("__"):
            continue
        try:
            out[n] = getattr(module, n)
        except AttributeError:  # a submodule named in __all__ (softlanding.thesis)
            out[n] = importlib.import_module(f"{name}.{n}")
    return out


def _documented() -> dict[str, str]:
    """Where each public object is documented: ``{"softlanding.x.Name": ...}`` from the package
    that owns it (a name the top-level package re-exports from a subpackage is documented there
    once, and linked from the top-level page)."""
    home = {}
    for name in API_PACKAGES[1:] + API_PACKAGES[:1]:
        for n, obj in _public(name).items():
            home.setdefault(id(obj), f"{name}.{n}")
    return home


def _submodules(name: str) -> list[str]:
    """The public (not underscored) modules of the package ``name`` (none for the top level)."""
    import pkgutil

    if name in ("softlanding", "softlanding.thesis"):
        return []
    module = importlib.import_module(name)
    if not hasattr(module, "__path__"):  # a module, not a package
        return []
    # a module shadowed by a public name of its package (``softlanding.sim.simulate``, the function) is
    # described by that name's page
    return [
        f"{name}.{info.name}"
        for info in pkgutil.iter_modules(module.__path__)
        if not info.name.startswith("_") and not callable(getattr(module, info.name, None))
    ]


def _write(page: Path, text: str) -> None:
    if not page.exists() or page.read_text() != text:
        page.write_text(text)


def write_api_pages(app=None) -> None:
    """Write ``docs/api/<package>.rst`` from each package's ``__all__`` (one page per object).

    The reference is generated, so a name exported from a package appears in it (and a name
    removed disappears) without editing the documentation.
    """
    out = DOCS / "api"
    if out.exists():  # generated: a name no longer exported leaves no page behind
        import shutil

        shutil.rmtree(out)
    out.mkdir()
    home = _documented()
    index = [
        "API reference",
        "=============",
        "",
        "The public API: the names of ``softlanding`` and of the ``__all__`` of each subpackage,",
        "lowest layer first (model, records, sim, design, control, estimation, identification,",
        "plotting; the thesis' studies on top).",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ]
    headings = {
        "class": "Classes",
        "function": "Functions",
        "data": "Constants",
        "module": "Modules",
        "elsewhere": "Also exported here",
    }
    for name in API_PACKAGES:
        groups: dict[str, list[str]] = {k: [] for k in headings}
        for n, obj in sorted(_public(name).items(), key=lambda item: item[0].lower()):
            documented_at = home[id(obj)]
            groups["elsewhere" if documented_at != f"{name}.{n}" else _kind(obj)].append(n)
        title = f"``{name}``"
        lines = [
            title,
            "=" * len(title),
            "",
            f".. automodule:: {name}",
            "   :no-members:",
            "",
            f".. currentmodule:: {name}",
            "",
        ]
        for kind, members in groups.items():
            if not members:
                continue
            lines += [headings[kind], "-" * len(headings[kind]), ""]
            if kind == "elsewhere":
                lines += [f"* :obj:`{n} <{home[id(_public(name)[n])]}>`" for n in members] + [""]
                continue
            lines += [".. autosummary::", "   :toctree: generated", ""]
            lines += [f"   {m}" for m in members] + [""]
        submodules = _submodules(name)
        if submodules:
            lines += [
                "Modules",
                "-------",
                "",
                "Where the names above are defined (each module's own description; the names are",
                "documented once, above).",
                "",
                ".. toctree::",
                "   :maxdepth: 1",
                "",
            ]
            lines += [f"   modules/{m}" for m in submodules] + [""]
            (out / "modules").mkdir(exist_ok=True)
            for m in submodules:
                title = f"``{m}``"
                _write(
                    out / "modules" / f"{m}.rst",
                    "\n".join([title, "=" * len(title), "", f".. automodule:: {m}", "   :no-members:", ""]),
                )
        text = "\n".join(lines)
        page = out / f"{name}.rst"
        if not page.exists() or page.read_text() != text:
            page.write_text(text)
        index.append(f"   {name}")
    text = "\n".join(index) + "\n"
    page = out / "index.rst"
    if not page.exists() or page.read_text() != text:
        page.write_text(text)


def _resolve_public(app, env, node, contnode):
    """Resolve a reference to a module path (``softlanding.design.optimal.solve_optimal``) by the
    object it names, to the page of the public name that documents that object
    (``softlanding.design.solve_optimal``); methods and attributes of public classes too.

    A reference to an object that exists but is not part of the public API (a module's helper, a
    private module) is shown as code without a link; a reference to a name that does not exist
    stays unresolved and fails the nitpicky build.
    """
    from sphinx.util.nodes import make_refnode

    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.lstrip("~.").startswith("softlanding"):
        return None
    target = target.lstrip("~.")
    parts = target.split(".")
    obj = None
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        rest = []
        break
    if obj is None:
        return None
    home = env.app.config._public_home if hasattr(env.app.config, "_public_home") else None
    if home is None:
        home = _documented()
        env.app.config._public_home = home
    name = home.get(id(obj))
    if name is None:  # a member of a public class: Class.method
        owner_name = ".".join(parts[:-1])
        try:
            owner = importlib.import_module(parts[0])
            for attr in owner_name.split(".")[1:]:
                owner = getattr(owner, attr)
        except (ImportError, AttributeError):
            owner = None
        owner_home = home.get(id(owner)) if owner is not None else None
        if owner_home is None:
            return contnode  # exists, not public: code without a link
        name = f"{owner_home}.{parts[-1]}"
    domain = env.get_domain("py")
    for objtype in ("class", "function", "method", "attribute", "property", "data", "exception", "module"):
        found = domain.objects.get(name)
        if found is not None:
            return make_refnode(app.builder, node["refdoc"], found.docname, found.node_id, contnode, name)
    del rest
    return contnode  # exists, not documented (e.g. an attribute without a docstring)


_ANCHOR = re.compile(r'^<a id="([^"]+)"></a>\s*$', flags=re.M)


def _markdown_for_sphinx(app, docname, source) -> None:
    """Turn the pages' explicit HTML anchors (``<a id="x"></a>``, kept for the repository's web
    view) into MyST targets, so that ``page.md#x`` links are checked and resolved by Sphinx."""
    if str(app.env.doc2path(docname)).endswith(".md"):
        text = _ANCHOR.sub(r"(\1)=", source[0])
        source[0] = text.replace("](../README.md", "](overview.md")


#: ``|x|`` in a docstring is plain-text math (an absolute value, a norm), not a reST substitution
_BARS = re.compile(r"(?<![\\|`])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![_|`])")


_UNDERSCORE = re.compile(r"(?<=[\w)])_(?=[\s,.;:)]|$)")


def _plain_text_math(app, what, name, obj, options, lines) -> None:
    """Escape the bars of ``|x|`` (absolute values, norms) in docstrings: the docstrings are read
    as plain text by ``help()`` too, where a backslash would only be noise."""
    for k, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("| ", "+-", "+=")):  # not a line block, a table
            line = _BARS.sub(r"\\|\1\\|", line)
        if "_" in line:  # χ_\\i, x_ : subscripts in plain-text math, not reST reference names
            line = _UNDERSCORE.sub(r"\\_", line.replace("_\\", "\\_\\\\"))
        lines[k] = line


def setup(app):
    write_api_pages()
    app.connect("autodoc-process-docstring", _plain_text_math, priority=100)
    app.connect("source-read", _markdown_for_sphinx)
    app.connect("missing-reference", _resolve_public)
    return {"parallel_read_safe": True}
