"""Test configuration: in CI (``CI`` set, as ``.ci/run`` does) hypothesis draws the same examples on
every run, so a red build is reproducible; locally it keeps exploring new examples."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
