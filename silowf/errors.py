"""Error types: every failure a user can cause or meet maps to one clear message and an exit status."""

from __future__ import annotations


class SilowfError(Exception):
    """Base class; ``exit_status`` is what the CLI returns."""

    exit_status = 1


class InputError(SilowfError):
    """Bad scene, campaign or command-line input (exit status 2). Nothing is written."""

    exit_status = 2


class EngineNotAvailable(InputError):
    """The requested engine (or one of its styles) is not installed."""


class EngineError(SilowfError):
    """The engine stopped with an error; ``engine_line`` is the engine's own ERROR line."""

    exit_status = 3

    def __init__(self, message: str, engine_line: str | None = None):
        super().__init__(message)
        self.engine_line = engine_line


class RunInterrupted(SilowfError):
    """The run was stopped (signal, wall-time limit, hang) before it finished."""

    exit_status = 4


class DumpFormatError(SilowfError):
    """A dump or HDF5 file is malformed; the message names the file, frame and line."""

    exit_status = 2
