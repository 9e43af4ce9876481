"""softlanding: soft-landing control of short-stroke single-coil reluctance actuators."""

__version__ = "0.1.0"


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache to the source of every compiled module.

    numba invalidates a cached function only when the file that defines it changes, not when a
    compiled function it calls from another file does (a documented limitation), so editing
    ``model/preisach.py`` would leave the integrator of ``sim/kernel.py`` running RAM-GP with the old
    code from the cache. Unless ``NUMBA_CACHE_DIR`` is set by the user, the cache lives in
    ``$XDG_CACHE_HOME/softlanding/numba-<hash>`` (default ``~/.cache``), the hash taken over the
    sources that use numba, so any change there compiles afresh; caches unused for two weeks are
    removed.
    """
    import hashlib
    import os
    import sys
    from pathlib import Path

    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        try:
            text = path.read_bytes()
        except OSError:
            continue
        if b"numba" in text:
            digest.update(str(path.relative_to(root)).encode() + b"\0" + text)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    cache = os.path.join(base, "softlanding", "numba-" + digest.hexdigest()[:16])
    try:
        os.makedirs(cache, exist_ok=True)
        os.utime(cache)  # marks it used (for the clean-up below)
    except OSError:
        return  # numba's default locations (next to the sources) are used
    os.environ["NUMBA_CACHE_DIR"] = cache
    # caches of other sources that nobody used for two weeks
    import shutil
    import time

    try:
        for other in Path(base, "softlanding").glob("numba-*"):
            if str(other) != cache and time.time() - other.stat().st_mtime > 14 * 86400:
                shutil.rmtree(other, ignore_errors=True)
    except OSError:
        pass
    if "numba" in sys.modules:  # imported before softlanding: numba read its configuration already
        sys.modules["numba"].config.CACHE_DIR = cache


_numba_cache_dir()
