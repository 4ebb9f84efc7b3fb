"""SIGINT and SIGTERM as a flag a command's main loop can wait on.

Commands that run until stopped (``opportune up``, ``demo``, ``replay``, every peer)
wait on this flag instead of dying mid-way, so their sessions and child processes
are always closed (see docs/zenoh.md: a session not closed can hang the exit).

Why the handler only stores the signal's number: Python runs a signal handler on the
main thread between two of its steps, wherever that thread is, so the handler must
not take a lock the main thread may be holding.  Two that did hung processes for
good at their stop: ``threading.Event.set`` takes the event's own lock, held for a
moment by every ``wait`` on the main thread (a launcher waits in 50 ms slices, so a
SIGTERM now and then found it held); and logging "got SIGTERM" from the handler took
the wire log's lock, held by the peer's loop while it takes its lines
(docs/zenoh.md, "Stopping").  So the handler only writes the flag's attributes (the
signal, how many came, when the last counted one did); :class:`StopFlag` reads them in
``is_set``, ``wait`` and ``hurry``, and the peer logs the signal from its loop.
"""

from __future__ import annotations

import faulthandler
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

POLL_S = 0.05  # how soon a waiter sees a signal: wait() looks at the flag this often
# A signal this soon after the last one counted is that one again, not a second Ctrl-C: some
# wrappers (a shell script that traps INT and passes it on, a task runner) deliver one key press
# as two SIGINTs within milliseconds, and a second press comes a good deal later than this.
SAME_PRESS_S = 0.3
# The signal a launcher sends a peer that did not stop in time, just before it kills it: the
# peer writes every thread's stack to its stderr, so its log says where it was stuck.
STACKS_SIGNAL = signal.SIGUSR1


class StopFlag(threading.Event):
    """An event that a SIGINT or SIGTERM sets without a lock (``heard`` names the first).

    Any thread may still ``set`` it the usual way (a peer whose launcher is gone)."""

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None  # written by the handler alone
        self.count = 0  # how many SIGINTs and SIGTERMs came (SAME_PRESS_S apart): a second asks to hurry
        self.last: float | None = None  # when the last one counted came (time.monotonic)

    @property
    def heard(self) -> str | None:
        """The name of the signal that set it (SIGTERM, SIGINT); None if none did."""
        return None if self.signum is None else signal.Signals(self.signum).name

    @property
    def again(self) -> bool:
        """Whether a second signal came (Ctrl-C pressed twice): the stop is to hurry."""
        return self.count >= 2

    def hurry(self) -> Callable[[], bool]:
        """What a stop that begins now asks while it waits: true once a signal comes after now
        (the first, when the run ended on its own), or a second one has come (``again``)."""
        before = self.count
        return lambda: self.again or self.count > before

    def is_set(self) -> bool:
        return self.signum is not None or super().is_set()

    def wait(self, timeout: float | None = None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.is_set():
            left = POLL_S if deadline is None else min(POLL_S, deadline - time.monotonic())
            if left <= 0:
                return False
            super().wait(left)
        return True


def stop_on_signals() -> StopFlag:
    """A flag set by the first SIGINT or SIGTERM, and counting them (``again``); call from the main thread."""
    stop = StopFlag()

    def handler(signum: int, _frame: Any) -> None:
        # attributes written, nothing else: no lock, no logging, no I/O (the module's docstring)
        now = time.monotonic()  # a C call that takes no lock
        if stop.last is None or now - stop.last >= SAME_PRESS_S:
            stop.count += 1
            stop.last = now
        if stop.signum is None:
            stop.signum = signum

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def stacks_on_request() -> None:
    """On :data:`STACKS_SIGNAL`, write every thread's Python stack to stderr.

    ``faulthandler`` writes from its C handler, with no Python lock and without waiting for the
    main thread, so it answers even when the interpreter's threads are all stuck."""
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
