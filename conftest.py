"""Suite-wide settings.

Under CI (``CI`` set) hypothesis runs derandomized, so a CI run is reproducible; locally it
explores new examples on every run. ``.hypothesis/`` stays out of the repository.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
