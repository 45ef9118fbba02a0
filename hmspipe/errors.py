"""Exceptions meant for a person: the CLI turns them into one-line errors and exit codes."""


class HmspipeError(Exception):
    """Base class of every error hmspipe raises on purpose."""

    exit_code = 1


class ParameterError(HmspipeError, ValueError):
    """A parameter is out of its physical or numerical range."""

    exit_code = 2

    def __init__(self, name: str, value, allowed: str, problem: str = "is out of range"):
        self.name, self.value, self.allowed, self.problem = name, value, allowed, problem
        super().__init__(f"{name} = {self.text()}")

    def text(self) -> str:
        """What is wrong with the value, without its name: "'abc' is not a number: U >= 0"."""
        return f"{self.value!r} {self.problem}" + (f": {self.allowed}" if self.allowed else "")


class StoreError(HmspipeError):
    """A results file cannot be read, is not an hmspipe store, or would be overwritten."""

    exit_code = 2
