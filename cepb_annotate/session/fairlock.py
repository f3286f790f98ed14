"""A reentrant lock that serves its waiters in the order they came.

The app holds one lock around every session call, and a redraw holds it while it paints.
:class:`threading.RLock` hands the lock to whichever waiter the scheduler wakes first,
so under a stream of edits and redraws (a drag, a loaded machine) the autosave thread
can wait for seconds while the others take the lock in turn: edits acknowledged long
ago are then not yet on disk. :class:`FairRLock` queues the waiters, so a save waits
for at most the holds already queued before it.
"""

from __future__ import annotations

import threading
from collections import deque
from types import TracebackType


class FairRLock:
    """A reentrant, first-come first-served lock (a context manager, like ``threading.RLock``)."""

    def __init__(self) -> None:
        self._cond = threading.Condition(threading.Lock())
        self._owner: int | None = None
        self._depth = 0
        self._queue: deque[object] = deque()

    def acquire(self) -> bool:
        me = threading.get_ident()
        with self._cond:
            if self._owner == me:
                self._depth += 1
                return True
            ticket = object()
            self._queue.append(ticket)
            while self._owner is not None or self._queue[0] is not ticket:
                self._cond.wait()
            self._queue.popleft()
            self._owner, self._depth = me, 1
            return True

    def release(self) -> None:
        with self._cond:
            if self._owner != threading.get_ident():
                raise RuntimeError("release of a FairRLock not held by this thread")
            self._depth -= 1
            if self._depth == 0:
                self._owner = None
                self._cond.notify_all()

    def __enter__(self) -> bool:
        return self.acquire()

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
