"""Where compiled kernels are cached.

Numba's ``cache=True`` checks only the source file of each function, but the closed loop
inlines kernels from many files: editing one of them would leave a stale compiled loop.
Unless ``NUMBA_CACHE_DIR`` is set, the cache lives in a folder keyed by a hash of the whole
package's source, so any change to any kernel recompiles everything once.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def source_digest(package_dir: Path) -> str:
    """SHA-1 (first 16 hex digits) of every ``.py`` file of the package, in path order."""
    digest = hashlib.sha1()
    for path in sorted(package_dir.rglob("*.py")):
        digest.update(str(path.relative_to(package_dir)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


AUTO_MARK = "QUADFIELD_NUMBA_CACHE_DIR_AUTO"
"""Environment variable holding the folder quadfield itself put in ``NUMBA_CACHE_DIR``, so a
process started from here (which inherits both) can tell that value from a user's choice."""


def configure() -> str | None:
    """Point numba's cache at the source-keyed folder; returns it (None if the user set one).

    Before numba is imported this only sets ``NUMBA_CACHE_DIR`` for this process (and the
    processes it starts), so importing quadfield does not load the compiler. A value that
    quadfield set in a parent process is replaced by this package's own folder."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen and chosen != os.environ.get(AUTO_MARK):
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = str(base / "quadfield" / f"numba-{source_digest(Path(__file__).parent)}")
    os.environ[AUTO_MARK] = folder
    os.environ["NUMBA_CACHE_DIR"] = folder  # numba reads it when it is imported
    numba = sys.modules.get("numba")
    if numba is not None:  # imported already: tell it directly
        numba.config.CACHE_DIR = folder
    return folder
