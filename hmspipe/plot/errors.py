"""The errors of a plot request that cannot be met as given."""

from __future__ import annotations

from ..errors import HmspipeError


class PlotError(HmspipeError, ValueError):
    """A plot request that cannot be met as given (kind, output format, selection)."""

    exit_code = 2


class SelectError(PlotError):
    """A --select specification that does not parse or names no case of the store."""


class OverlayError(PlotError):
    """An --overlay that cannot be drawn: not a branches store, or no line of it matches."""
