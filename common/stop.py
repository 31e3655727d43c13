"""How both SITL processes end on SIGTERM or SIGINT: the signal raises :class:`Stop` in the
main loop, which then says goodbye, closes its sockets and writes its record."""

from __future__ import annotations

import signal

_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class Stop(Exception):
    """SIGTERM/SIGINT: end the run cleanly."""


def _raise_stop(signum: int, _frame: object) -> None:
    raise Stop(signal.Signals(signum).name)


def raise_stop_on_signals() -> dict:
    """Install the handlers; returns the previous ones for :func:`restore_signals`."""
    return {s: signal.signal(s, _raise_stop) for s in _SIGNALS}


def restore_signals(previous: dict) -> None:
    for s, handler in previous.items():
        signal.signal(s, handler)


def ignore_stop_signals() -> None:
    """The run is ending: a second SIGTERM/Ctrl-C must not cut short what it still has to do
    (closing its links, writing its record); :func:`restore_signals` undoes it."""
    for s in _SIGNALS:
        signal.signal(s, signal.SIG_IGN)
