"""A command's output folder as one unit: the previous outputs, whole, or the new ones, whole.

``quadfield run`` and ``quadfield paper`` write into a staging folder beside ``--out``
(``.NAME.quadfield-PID-TOKEN``), finish it with ``manifest.json`` (every file's size and
SHA-256), and then swap it with ``--out`` in one atomic exchange (Linux ``renameat2``
``RENAME_EXCHANGE``; elsewhere two renames, with a gap of microseconds). Whatever stops a
command (an error, a full disk, a file-size limit, Ctrl-C before the outputs are complete,
SIGKILL at any instant), a reader of ``--out`` sees the previous outputs or the new ones,
never a mixture. The next command on the same folder removes the stale staging folders.

An exclusive lock (``flock``) on the folder and on its staging folder keeps a second command
off the same ``--out`` while the first runs: it is refused at once with one line.
``--force`` replaces a previous command's outputs (the files its manifest lists) and the
files the new command writes; any other files found there are kept, carried into the new
folder as hard links; a folder holding other folders or special files is refused.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import stat
import sys
import time
from pathlib import Path
from typing import Any

from quadfield.errors import InputError

MANIFEST = "manifest.json"
"""The file that lists a folder's outputs (name -> size in bytes and SHA-256)."""
_STAGING = ".quadfield-"
_RENAME_EXCHANGE = 2


class OutputError(OSError):
    """Writing a command's outputs failed (a full disk, a file-size limit, a lost folder);
    ``str()`` is one line."""


def staging_prefix(out: Path) -> str:
    """The name prefix of ``out``'s staging folders (they lie beside it)."""
    return f".{out.name}{_STAGING}"


class OutputFolder:
    """The output folder ``out`` of one command, locked while the command writes.

    Use as a context manager: ``path`` is the staging folder to write into; ``commit()``
    puts it in place of ``out`` as one unit. Leaving the block without ``commit()`` (an
    exception) removes the staging folder and leaves ``out`` as it was."""

    def __init__(self, out: str | Path, *, force: bool, writes: str, command: str) -> None:
        """``out`` the folder; ``force`` replace a previous command's outputs there;
        ``writes`` what the command writes (for the refusal); ``command`` its name (for the
        manifest)."""
        self.out = Path(out)
        self.given = Path(out)  # as the user wrote it, for messages
        self.force = force
        self.writes = writes
        self.command = command
        self.path = self.out  # the staging folder once open
        self._fds: list[int] = []
        self._committed = False
        self._created: list[Path] = []  # folders this command created, deepest first

    # ------------------------------------------------------------------------------------
    # opening

    def __enter__(self) -> OutputFolder:
        try:
            self._open()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        try:
            if not self._committed:
                if self.path != self.out:
                    _remove_tree(self.path)
                for folder in self._created:  # an abandoned command leaves no empty folders
                    try:
                        folder.rmdir()
                    except OSError:
                        break
        finally:
            self._release()

    def _open(self) -> None:
        _refuse_unfit(self.given)
        # a symbolic link to a folder: the command writes the folder it names
        out = self.out = Path(os.path.realpath(self.given))
        missing = [out, *out.parents]
        self._created = [f for f in missing[: _first_existing(missing)]]
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self._created = []
            raise InputError(
                "--out", None, f"cannot create '{self.given}': {exc.strerror}"
            ) from None
        self._lock_folder()
        _remove_stale_staging(out)
        _check_contents(out, self.force, self.writes, self.given)
        staging = out.parent / f"{staging_prefix(out)}{os.getpid()}-{secrets.token_hex(4)}"
        try:
            staging.mkdir(mode=0o777)
        except OSError as exc:
            raise InputError(
                "--out",
                None,
                f"cannot write beside '{self.given}' ({exc.strerror}): outputs are written in a "
                f"folder next to it and then moved into place",
            ) from None
        self.path = staging
        self._fds.append(_lock(staging, blocking=False))

    def _lock_folder(self) -> None:
        """Lock ``out`` itself; the folder a path names can change under us (an exchange by
        another command), so lock, then check the path still names the locked folder."""
        for _ in range(20):
            try:
                fd = _lock(self.out, blocking=False)
            except BlockingIOError:
                raise InputError(
                    "--out",
                    None,
                    f"'{self.given}' is being written by another quadfield command: wait for it "
                    f"to finish or choose another folder",
                ) from None
            except OSError as exc:
                raise InputError(
                    "--out", None, f"cannot use '{self.given}': {exc.strerror}"
                ) from None
            if _same_file(fd, self.out):
                self._fds.append(fd)
                return
            os.close(fd)
            time.sleep(0.01)
        raise InputError("--out", None, f"'{self.given}' keeps changing: another command?")

    def _release(self) -> None:
        for fd in self._fds:
            with contextlib.suppress(OSError):
                os.close(fd)  # closing drops the lock
        self._fds.clear()

    # ------------------------------------------------------------------------------------
    # committing

    def commit(self, extra: dict[str, Any] | None = None) -> None:
        """Write ``manifest.json`` (the files, ``extra`` facts about the run) and put the
        staging folder in place of ``out`` as one unit. Raises ``OutputError`` (one line)
        when writing fails; ``out`` is then as it was."""
        staging = self.path
        try:
            _remove_temporaries(staging)
            files = _describe_files(staging)
            manifest = {
                "quadfield": _version(),
                "command": self.command,
                "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                **(extra or {}),
                "files": files,
            }
            (staging / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
            _carry_other_files(self.out, staging, set(files) | {MANIFEST})
            _fsync_folder(staging)
            _exchange(staging, self.out)
        except OSError as exc:
            raise OutputError(exc.errno, _one_line_os_error(exc, self.given)) from None
        self._committed = True
        # ``staging`` now names the previous outputs: remove them (a SIGKILL here leaves
        # them for the next command on this folder to remove)
        _remove_tree(staging)


def _first_existing(folders: list[Path]) -> int:
    for i, folder in enumerate(folders):
        if os.path.lexists(folder):
            return i
    return len(folders)


def _refuse_unfit(out: Path) -> None:
    """Refuse, before anything is created, an ``--out`` that cannot be a command's folder."""
    try:
        if out.is_symlink() and not out.exists():
            raise InputError("--out", None, f"'{out}' is a symbolic link to nothing")
        if out.exists() and not out.is_dir():
            raise InputError("--out", None, f"'{out}' exists and is not a folder")
        here, target = Path.cwd().resolve(), out.resolve()
    except OSError as exc:
        raise InputError("--out", None, f"cannot use '{out}': {exc.strerror}") from None
    if target == Path(target.anchor) or here == target or target in here.parents:
        raise InputError(
            "--out",
            None,
            f"'{out}' is the current folder or holds it: a command's outputs replace their "
            f"folder as a whole, so give them a folder of their own (e.g. --out out/run)",
        )


def _check_contents(folder: Path, force: bool, writes: str, out: Path) -> None:
    """Refuse a non-empty ``folder`` (named ``out`` by the user) without ``force``, and one
    holding folders or special files even with it."""
    try:
        with os.scandir(folder) as it:
            entries = list(it)
    except OSError as exc:
        raise InputError("--out", None, f"cannot read '{out}': {exc.strerror}") from None
    if not entries:
        return
    if not force:
        raise InputError(
            "--out",
            None,
            f"'{out}' exists and is not empty: choose another folder, or give --force to "
            f"replace {writes} there (other files are kept)",
        )
    odd = [e.name for e in entries if not (e.is_file(follow_symlinks=False) or e.is_symlink())]
    if odd:
        shown = ", ".join(sorted(odd)[:3]) + (", ..." if len(odd) > 3 else "")
        raise InputError(
            "--out",
            None,
            f"'{out}' holds folders or special files ({shown}) that are not a command's "
            f"outputs: choose another folder",
        )


def _remove_temporaries(folder: Path) -> None:
    """Remove the hidden temporary files a writer killed mid-write left in ``folder``."""
    for entry in os.scandir(folder):
        if entry.name.startswith(".") and entry.name.endswith(".tmp"):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)


def _describe_files(folder: Path) -> dict[str, dict[str, Any]]:
    files = {}
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        if entry.name == MANIFEST or entry.name.startswith("."):
            continue
        digest = hashlib.sha256()
        with open(entry.path, "rb") as f:
            while block := f.read(1 << 20):
                digest.update(block)
        files[entry.name] = {"bytes": entry.stat().st_size, "sha256": digest.hexdigest()}
    return files


def previous_outputs(out: Path) -> set[str]:
    """The names of the outputs a previous command left in ``out``: those its manifest lists
    (and the manifest); none without a readable manifest (a folder from before manifests:
    only the files the new command writes are replaced there, the rest is kept)."""
    try:
        listed = json.loads((out / MANIFEST).read_text())["files"]
        return {str(name) for name in listed} | {MANIFEST}
    except (OSError, ValueError, KeyError, TypeError):
        return set()


def _carry_other_files(out: Path, staging: Path, written: set[str]) -> None:
    """Hard-link into ``staging`` the files of ``out`` that are neither this command's nor a
    previous command's outputs (a user's notes, say), so that the exchange keeps them."""
    old = previous_outputs(out)
    with os.scandir(out) as it:
        for entry in it:
            if entry.name in written or entry.name in old or entry.name.startswith(_STAGING):
                continue
            target = staging / entry.name
            try:
                os.link(entry.path, target, follow_symlinks=False)
            except OSError:
                shutil.copy2(entry.path, target, follow_symlinks=False)


def _exchange(staging: Path, out: Path) -> None:
    """Swap the folders ``staging`` and ``out`` atomically where the system can."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = getattr(libc, "renameat2", None)
        if renameat2 is not None:
            at_fdcwd = -100
            result = renameat2(
                at_fdcwd, os.fsencode(staging), at_fdcwd, os.fsencode(out), _RENAME_EXCHANGE
            )
            if result == 0:
                _fsync_folder(out.parent)
                return
            code = ctypes.get_errno()
            if code not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
                raise OSError(code, os.strerror(code), str(out))
    aside = out.parent / f"{staging_prefix(out)}{os.getpid()}-{secrets.token_hex(4)}-old"
    os.rename(out, aside)
    os.rename(staging, out)
    os.rename(aside, staging)


def _lock(folder: Path, blocking: bool) -> int:
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BaseException:
        os.close(fd)
        raise
    return fd


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _remove_stale_staging(out: Path) -> None:
    """Remove the staging folders of ``out`` that no live command holds."""
    prefix = staging_prefix(out)
    with contextlib.suppress(OSError), os.scandir(out.parent) as it:
        stale = [Path(e.path) for e in it if e.name.startswith(prefix)]
    for folder in stale:
        try:
            fd = _lock(folder, blocking=False)
        except OSError:
            continue  # held by a live command, or gone
        try:
            _remove_tree(folder)
        finally:
            os.close(fd)


def _remove_tree(folder: Path) -> None:
    """Remove ``folder`` and everything in it, as far as possible (never raises)."""
    if folder.is_dir() and not folder.is_symlink():
        shutil.rmtree(folder, ignore_errors=True)


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _version() -> str:
    from quadfield import __version__

    return __version__


def _one_line_os_error(exc: OSError, out: Path) -> str:
    """The problem of a failed write, one line, naming the file (the caller says where)."""
    return f"{exc.strerror or exc} ({exc.filename or out})"


def is_regular_target(path: Path) -> bool:
    """Whether ``path`` is absent or a regular file (a link to one included): what may be
    replaced by a written file (never a device, a FIFO, a socket or a folder)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return stat.S_ISREG(mode)
