"""Signals a long command turns into Ctrl-C, so its cleanup runs the same way for both."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def term_as_interrupt() -> Iterator[None]:
    """Raise KeyboardInterrupt on SIGTERM (a `kill`, a time limit) while the block runs.

    The command's Ctrl-C cleanup (temporary files removed, checkpoints kept) then runs for a
    SIGTERM too, instead of the process dying where it stands. Handlers exist in the main
    thread only; elsewhere the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
