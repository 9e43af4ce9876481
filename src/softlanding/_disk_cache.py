"""Results computed once per machine and read back afterwards: small JSON files under
``$XDG_CACHE_HOME/softlanding/<kind>/`` (default ``~/.cache``).

A cached result is named by a hash of everything it depends on (the caller passes the parts: the
sources that compute it, library versions, the inputs), so a change in any of them computes afresh.
An unreadable or damaged file is treated as missing and replaced; a read-only cache location is
skipped silently (the result is still returned by the caller). Nothing here imports the rest of
the package.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/softlanding`` (default ``~/.cache/softlanding``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "softlanding")


def source_stamp() -> str:
    """SHA-256 (first 16 hex digits) of the package's Python sources and presets: a result keyed by
    it is reused only by the code that computed it (an upgraded or edited toolkit computes afresh)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*")):
        if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_file(kind: str, name: str, parts: Iterable[bytes | str], digits: int = 20) -> Path:
    """Path of the cached result ``name`` of ``kind``, keyed by the SHA-256 of ``parts``.

    Parameters
    ----------
    kind : str
        Folder of this kind of result, e.g. ``"identifiability"``.
    name : str
        Readable start of the file name, e.g. ``"fk-reduced"``.
    parts : iterable of bytes or str
        Everything the result depends on (source texts, versions, inputs), hashed in order as one
        byte string (give parts whose boundaries cannot shift, e.g. end a variable part with ``;``).
    digits : int
        Hex digits of the hash kept in the file name.
    """
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode() if isinstance(p, str) else bytes(p))
    return cache_root() / kind / f"{name}-{h.hexdigest()[:digits]}.json"


def read_json(path: Path):
    """The JSON stored at ``path``, or None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write_json(path: Path, data) -> bool:
    """Store ``data`` at ``path`` atomically (a reader never sees half a file); False when the
    location is not writable."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data), encoding="utf-8")
        os.replace(tmp, path)
        return True
    except OSError:
        return False
