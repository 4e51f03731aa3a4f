"""Ctrl-C and SIGTERM during a run: a clean stop, and signals held off while nodes start or stop.

:class:`InterruptSignals` makes SIGTERM stop a run as Ctrl-C does (the orchestrator stops
the nodes and closes the bag); :func:`signals_deferred` holds both off around starting or
stopping the nodes, so that none is left running. ROS-free.
"""

import signal
import threading
from contextlib import contextmanager

__all__ = ['INTERRUPTED', 'STOP_SIGNALS', 'InterruptSignals', 'signals_deferred']

INTERRUPTED = 'interrupted by the user'
"""The failure of a run stopped by SIGINT (Ctrl-C) or SIGTERM (the nodes are stopped, the
bag closed)."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class InterruptSignals:
    """While active, SIGTERM stops a run as Ctrl-C does (the orchestrator's clean stop:
    nodes stopped, bag closed); ``exit_status`` is then 128 + the signal (130, 143).

    Only the first signal interrupts: a second one (a Ctrl-C pressed twice, a SIGTERM after
    a SIGINT) is noted and does not cut the clean stop short; it could otherwise land after
    the first had ended the run and before :func:`signals_deferred` holds signals off.
    SIGKILL still ends the orchestrator at once."""

    def __init__(self):
        self.received = []
        self._previous = {}

    def __enter__(self):
        def on_signal(number, frame):
            self.received.append(number)
            if len(self.received) == 1:
                raise KeyboardInterrupt
        self._previous = {number: signal.signal(number, on_signal) for number in STOP_SIGNALS}
        return self

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        return False

    @property
    def exit_status(self) -> int:
        return 128 + (self.received[0] if self.received else signal.SIGINT)


@contextmanager
def signals_deferred(block: bool = True):
    """SIGINT and SIGTERM held off while the nodes are started or stopped, and taken as
    usual afterwards: each node is in a process group of its own, so one that a signal kept
    the orchestrator from stopping would run on (a second Ctrl-C during the clean stop did
    that).

    The signals are blocked in this thread (``pthread_sigmask``; not with ``block=False``,
    while a node is started, as a child inherits the mask and would not see its own SIGINT).
    Blocking alone does not hold them off: the middleware's threads do not block them, the
    kernel hands the signal to one of those, and Python runs its handler in the main thread
    all the same. So the handlers are replaced too, by one that notes the signal; on
    leaving, the previous handlers are back and each signal noted is raised again, once.
    Handlers run in the main thread only: in another, nothing needs deferring.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted = []
    previous = {number: signal.signal(number, lambda number, frame: noted.append(number))
                for number in STOP_SIGNALS}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if block else None
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)   # a pending one: taken now
        for number in dict.fromkeys(noted):
            signal.raise_signal(number)
