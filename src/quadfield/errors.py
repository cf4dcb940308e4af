"""Errors that reach users: one clear message naming the file, the key and the problem."""

from __future__ import annotations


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

    @property
    def message(self) -> str:
        """The one-line message: ``where: key: problem``."""
        if self.key:
            return f"{self.where}: key '{self.key}': {self.problem}"
        return f"{self.where}: {self.problem}"
