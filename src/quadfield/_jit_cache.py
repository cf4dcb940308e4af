"""Where compiled kernels are cached.

Numba's ``cache=True`` checks only the source file of each function, but the closed loop
inlines kernels from many files: editing one of them would leave a stale compiled loop.
Unless ``NUMBA_CACHE_DIR`` is set, the cache lives in a folder keyed by a hash of the whole
package's source, so any change to any kernel recompiles everything once. That folder sits in
a folder of its own for this checkout (keyed by the package folder's path), so that two
checkouts never share or delete each other's kernels::

    ~/.cache/quadfield/<checkout key>/numba-<source digest>/

When a new source digest's folder is created, the older ``numba-*`` folders of the same
checkout are removed: only the current source's kernels are kept.

Run as a script, without importing the package (so nothing needs to be installed),
``python src/quadfield/_jit_cache.py --folder`` prints the folder this checkout's kernels go
to (``NUMBA_CACHE_DIR`` when the user set it) and ``--checkout-folder`` the checkout's own
folder, whatever ``NUMBA_CACHE_DIR`` says (``make clean`` removes that one).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
"""The package folder these kernels are compiled from."""
PREFIX = "numba-"
"""Name of a source digest's folder: ``numba-<digest>``."""
CHECKOUT_NOTE = "checkout.txt"
"""File in a checkout's folder naming the package folder it belongs to."""


def source_digest(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-1 (first 16 hex digits) of every ``.py`` file of the package, in path order."""
    digest = hashlib.sha1()
    for path in sorted(package_dir.rglob("*.py")):
        digest.update(str(path.relative_to(package_dir)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def checkout_key(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-1 (first 12 hex digits) of the package folder's resolved path: one per checkout."""
    return hashlib.sha1(str(package_dir.resolve()).encode()).hexdigest()[:12]


def cache_base() -> Path:
    """``$XDG_CACHE_HOME/quadfield`` (``~/.cache/quadfield`` by default): every checkout's
    folder is in it."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadfield"


def checkout_folder(package_dir: Path = PACKAGE_DIR) -> Path:
    """This checkout's folder under ``cache_base()``, holding its ``numba-<digest>`` folder."""
    return cache_base() / checkout_key(package_dir)


def auto_folder(package_dir: Path = PACKAGE_DIR) -> Path:
    """The folder quadfield caches kernels in when the user set no ``NUMBA_CACHE_DIR``."""
    return checkout_folder(package_dir) / f"{PREFIX}{source_digest(package_dir)}"


AUTO_MARK = "QUADFIELD_NUMBA_CACHE_DIR_AUTO"
"""Environment variable holding the folder quadfield itself put in ``NUMBA_CACHE_DIR``, so a
process started from here (which inherits both) can tell that value from a user's choice."""


def user_folder() -> str | None:
    """The ``NUMBA_CACHE_DIR`` the user chose, or None (unset, or set by quadfield itself)."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen and chosen != os.environ.get(AUTO_MARK):
        return chosen
    return None


def create(folder: Path) -> bool:
    """Create the digest folder ``folder`` if it is not there; when this call created it,
    remove the other ``numba-*`` folders beside it (older sources of the same checkout) and
    return True. Failures to create or remove are ignored: numba then creates the folder
    itself, or caches nothing."""
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        folder.mkdir()
    except OSError:  # there already (another process made it), or not creatable here
        return False
    note = folder.parent / CHECKOUT_NOTE
    if not note.exists():
        with contextlib.suppress(OSError):
            note.write_text(f"{PACKAGE_DIR}\n")
    for sibling in folder.parent.glob(f"{PREFIX}*"):
        if sibling != folder and sibling.is_dir() and not sibling.is_symlink():
            shutil.rmtree(sibling, ignore_errors=True)
    return True


def configure() -> str | None:
    """Point numba's cache at this checkout's source-keyed folder; returns it (None if the
    user set ``NUMBA_CACHE_DIR``, which is then left as it is).

    Before numba is imported this only sets ``NUMBA_CACHE_DIR`` for this process (and the
    processes it starts), so importing quadfield does not load the compiler. A value that
    quadfield set in a parent process is replaced by this package's own folder. The folder is
    created here; creating it removes this checkout's older source folders (see ``create``)."""
    if user_folder() is not None:
        return None
    path = auto_folder()
    if not path.is_dir():
        create(path)
    folder = str(path)
    os.environ[AUTO_MARK] = folder
    os.environ["NUMBA_CACHE_DIR"] = folder  # numba reads it when it is imported
    numba = sys.modules.get("numba")
    if numba is not None:  # imported already: tell it directly
        numba.config.CACHE_DIR = folder
    return folder


def _main(argv: list[str]) -> int:
    """``--folder`` or ``--checkout-folder``: print that folder (see the module docstring)."""
    if argv == ["--folder"]:
        print(user_folder() or auto_folder())
        return 0
    if argv == ["--checkout-folder"]:
        print(checkout_folder())
        return 0
    print("usage: python src/quadfield/_jit_cache.py --folder | --checkout-folder", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
