"""Where the project's shared data lives: ``../shared`` beside the repository (as CI lays
it out), else ``$PBSENSOR_SHARED``, else ``/work/shared``."""

import os
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def _find():
    for cand in (os.environ.get("PBSENSOR_SHARED"), _REPO.parent / "shared", "/work/shared"):
        if cand and (Path(cand) / "data" / "vendor_rpc").is_dir():
            return Path(cand)
    raise RuntimeError("shared/ data not found beside the repository; set PBSENSOR_SHARED")


SHARED = _find()
VENDOR_DIR = str(SHARED / "data" / "vendor_rpc")
