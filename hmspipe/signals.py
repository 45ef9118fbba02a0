"""Ctrl-C and SIGTERM, the same from the first instant of a command to its last.

A signal is always remembered (`pending`). While a command works (`raising()`), it is also
raised at once as KeyboardInterrupt (SIGTERM: `Terminated`, a KeyboardInterrupt), so that
whatever runs stops; an exception raised in a signal handler can land in a destructor or a
weakref callback, where Python prints and drops it, so the run loop asks again
(`check()`) and the command's end looks at what is pending. Before the command starts
(imports) and after it has written its results, a signal only ends the process with the
exit code it asks for (130 or 143) and one line.

This module imports only the standard library: the entry point installs it first.
"""

from __future__ import annotations

import os
import signal
import sys

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
_STATE = {"signal": None, "raising": False}


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C: stop, keep what is finished, say so."""


def _handler(signum, frame):
    _STATE["signal"] = signum
    if _STATE["raising"]:
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def install() -> None:
    """Remember SIGINT and SIGTERM from now on (the main thread only). A KeyboardInterrupt
    raised where Python can only drop it (a destructor, a weakref callback) is not printed:
    the signal is remembered and raised again where it can be handled (check)."""
    try:
        for sig in EXIT:
            signal.signal(sig, _handler)
    except ValueError:  # not the main thread: the caller's handlers stay
        return
    if getattr(sys.unraisablehook, "__name__", "") != "_unraisable":
        previous = sys.unraisablehook

        def _unraisable(unraisable):
            if isinstance(unraisable.exc_value, KeyboardInterrupt) and pending() is not None:
                return
            previous(unraisable)

        sys.unraisablehook = _unraisable


def raising(on: bool = True) -> None:
    """Raise signals where they land (while a command works), or only remember them."""
    _STATE["raising"] = on


def is_raising() -> bool:
    return _STATE["raising"]


def pending() -> int | None:
    return _STATE["signal"]


def clear() -> None:
    _STATE["signal"] = None


def check() -> None:
    """Raise a signal that came and was dropped (or came before raising was on)."""
    sig = _STATE["signal"]
    if sig is not None:
        raise Terminated() if sig == signal.SIGTERM else KeyboardInterrupt()


def exit_code(exc: BaseException | None = None) -> int:
    sig = _STATE["signal"]
    if sig is None:
        sig = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
    return EXIT.get(sig, 130)


def message(code: int) -> str:
    return "Terminated." if code == 143 else "Interrupted."


def finish_on_signal() -> None:
    """After the results are written: a signal now ends the process at once, with its code
    and one line (nothing is left to keep)."""

    def end(signum, frame):
        code = EXIT.get(signum, 130)
        try:
            sys.stdout.flush()
            print(message(code), file=sys.stderr, flush=True)
        finally:
            os._exit(code)

    try:
        for sig in EXIT:
            signal.signal(sig, end)
    except ValueError:
        pass
