"""The tool's own errors; the CLI turns each into a one-line message and an exit code."""


class TifluidError(Exception):
    """Base class: anything the tool reports to a user without a traceback."""

    exit_code = 1


class BadInput(TifluidError):
    """A preset, mesh file or argument is wrong. The message names the file, key and what was expected."""

    exit_code = 2


class Diverged(TifluidError):
    """The simulation produced non-finite positions or an exploding displacement."""

    exit_code = 3

    def __init__(self, message: str, step: int):
        super().__init__(message)
        self.step = step


class Interrupted(TifluidError):
    exit_code = 130
