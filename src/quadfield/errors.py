"""Errors that reach users: one clear message naming the file, the key and the problem.

Also the guards every reader of user files and values goes through (design §13), so that
hostile input ends as one ``InputError`` instead of a traceback, a hang or a huge message:
``read_text`` (regular files only, size capped, UTF-8), ``check_nesting`` (bounded depth),
``brief`` (a bounded, safe ``repr``) and ``clamp`` (bounded text).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import Any

MAX_PART_CHARS = 200
"""Longest ``where`` or ``key`` shown in a message (characters); longer ones are cut."""
MAX_PROBLEM_CHARS = 560
"""Longest ``problem`` shown in a message (characters); longer ones are cut (a whole message
stays under 1 000 characters)."""
MAX_BRIEF_CHARS = 80
"""Longest value quoted by ``brief`` (characters)."""
MAX_NESTING = 32
"""Deepest nesting of tables and lists accepted in user data (a scenario needs 5)."""
MAX_FILE_BYTES = 32 * 2**20
"""Largest user file read (bytes): 32 MiB, about 300 000 obstacles of a scenario."""
ELLIPSIS = "..."
"""What marks cut text."""


def printable(text: str) -> str:
    """``text`` on one line: control characters (newlines included) shown as escapes."""
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )


def clamp(text: str, limit: int) -> str:
    """``text`` cut to at most ``limit`` characters, an ellipsis marking the cut."""
    if len(text) <= limit:
        return text
    return text[: max(0, limit - len(ELLIPSIS))] + ELLIPSIS


def _one_line(text: str, limit: int) -> str:
    """``text`` joined onto one line, escaped and cut to ``limit`` characters (only the part
    that can be shown is escaped, so a huge text costs no more than a short one)."""
    head = clamp(str(text), 4 * limit + 8)
    return clamp(" ".join(printable(line) for line in head.splitlines()), limit)


def brief(value: Any, limit: int = MAX_BRIEF_CHARS) -> str:
    """A short ``repr`` of ``value`` for messages: at most ``limit`` characters, never raising.

    An integer too long to print (Python refuses more than 4300 digits) is shown by its
    length; containers are cut before they are formatted, so a list of millions of items
    costs no more than a short one."""
    try:
        if isinstance(value, bool) or value is None:
            return repr(value)
        if isinstance(value, int):
            digits = abs(value).bit_length() * 0.30103
            if digits > 60:
                return f"an integer of about {digits:.0f} digits"
            return clamp(repr(value), limit)
        if isinstance(value, str):
            return clamp(repr(value[: limit + 2]), limit)
        if isinstance(value, list | tuple):
            opening, closing = ("[", "]") if isinstance(value, list) else ("(", ")")
            parts: list[str] = []
            size = 0
            for item in value[:limit]:
                parts.append(brief(item, limit))
                size += len(parts[-1]) + 2
                if size > limit:
                    break
            more = ", ..." if len(parts) < len(value) else ""
            return clamp(opening + ", ".join(parts) + more + closing, limit)
        if isinstance(value, dict):
            items: list[str] = []
            size = 0
            for key in list(value)[:limit]:
                items.append(f"{brief(key, limit)}: {brief(value[key], limit)}")
                size += len(items[-1]) + 2
                if size > limit:
                    break
            more = ", ..." if len(items) < len(value) else ""
            return clamp("{" + ", ".join(items) + more + "}", limit)
        return clamp(repr(value), limit)
    except Exception:  # a value whose repr fails still gets a name
        return f"a {type(value).__name__}"


class InputError(ValueError):
    """Bad user input (a scenario, preset or option).

    ``where`` names the file or object, ``key`` the dotted key (or None), ``problem`` what is
    wrong. ``str(err)`` is the single line shown to users.
    """

    def __init__(self, where: str, key: str | None, problem: str) -> None:
        self.where = where
        self.key = key
        self.problem = problem
        super().__init__(self.message)

    def __reduce__(self) -> tuple:
        """Pickle by the three parts (an error crosses process boundaries whole)."""
        return (type(self), (self.where, self.key, self.problem))

    @property
    def message(self) -> str:
        """The one-line message: ``where: key 'KEY': problem`` (control characters escaped;
        ``where`` and ``key`` cut to ``MAX_PART_CHARS``, ``problem`` to
        ``MAX_PROBLEM_CHARS`` characters)."""
        where = _one_line(str(self.where), MAX_PART_CHARS)
        problem = _one_line(str(self.problem), MAX_PROBLEM_CHARS)
        if self.key:
            return f"{where}: key '{_one_line(str(self.key), MAX_PART_CHARS)}': {problem}"
        return f"{where}: {problem}"


def check_nesting(value: Any, where: str, key: str | None = None, limit: int = MAX_NESTING) -> None:
    """InputError unless ``value`` nests dicts, lists and tuples at most ``limit`` levels deep
    (a scalar is level 0). Walks without recursion, so any depth is measured safely."""
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, list | tuple):
            children = node
        else:
            continue
        if depth + 1 > limit:
            raise InputError(where, key, f"nested deeper than {limit} levels")
        stack.extend((c, depth + 1) for c in children if isinstance(c, dict | list | tuple))


def _file_kind(mode: int) -> str:
    """What a ``st_mode`` describes, for messages."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_text(
    path: str | os.PathLike[str], where: str, *, what: str = "file", max_bytes: int = MAX_FILE_BYTES
) -> str:
    """The UTF-8 text of the regular file at ``path``, at most ``max_bytes`` bytes.

    Anything else is one InputError naming ``where``: no such file, a name too long for the
    file system, a directory, FIFO, device or socket (refused without reading, so neither
    ``/dev/zero`` nor a FIFO without a writer can hold the process), a larger file, text that
    is not UTF-8. ``what`` names the kind of file in messages ("scenario file")."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InputError(where, None, f"cannot read {what}: no such file") from None
    except ValueError as exc:  # an embedded NUL
        raise InputError(where, None, f"not a valid path: {exc}") from None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise InputError(
                where, None, "the path is longer than the file system allows"
            ) from None
        raise InputError(where, None, f"cannot read {what}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(where, None, f"cannot read {what}: {_file_kind(info.st_mode)}")
        if info.st_size > max_bytes:
            raise InputError(
                where, None, f"{what} of {info.st_size} bytes, more than {max_bytes} allowed"
            )
        chunks = []
        size = 0
        while size <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise InputError(where, None, f"cannot read {what}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if size > max_bytes:
        raise InputError(where, None, f"{what} larger than {max_bytes} bytes")
    data = b"".join(chunks)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            where, None, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


def is_regular_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names an existing regular file (symbolic links followed); False for
    names the file system refuses (too long, NUL bytes) instead of an exception."""
    try:
        return stat.S_ISREG(os.stat(os.fspath(path)).st_mode)
    except (OSError, ValueError):
        return False


def path_exists(path: str | os.PathLike[str]) -> bool:
    """Whether anything exists at ``path``; False for names the file system refuses."""
    try:
        return Path(path).exists()
    except (OSError, ValueError):
        return False
