"""Errors that reach users: one clear message naming the file, the key and the problem."""

from __future__ import annotations


def printable(text: str) -> str:
    """``text`` on one line: control characters (newlines included) shown as escapes."""
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )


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
        """The one-line message: ``where: key 'KEY': problem`` (control characters escaped)."""
        problem = " ".join(printable(line) for line in self.problem.splitlines())
        if self.key:
            return f"{printable(self.where)}: key '{printable(self.key)}': {problem}"
        return f"{printable(self.where)}: {problem}"
