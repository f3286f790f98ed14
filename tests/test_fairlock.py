"""The app's lock serves waiters first come, first served (the autosave is never starved)."""

from __future__ import annotations

import threading

import pytest

from cepb_annotate.session.fairlock import FairRLock


def _queued(lock: FairRLock, n: int) -> None:
    while True:
        with lock._cond:
            if len(lock._queue) >= n:
                return


def test_waiters_get_the_lock_in_the_order_they_asked() -> None:
    lock = FairRLock()
    order: list[str] = []
    lock.acquire()
    threads = []
    for k, name in enumerate("abcd"):
        t = threading.Thread(target=lambda name=name: (lock.acquire(), order.append(name), lock.release()))
        t.start()
        _queued(lock, k + 1)  # each waiter is in the queue before the next one asks
        threads.append(t)
    lock.release()
    for t in threads:
        t.join()
    assert order == ["a", "b", "c", "d"]


def test_a_holder_that_asks_again_at_once_waits_behind_the_queue() -> None:
    # The starvation RLock allows: a thread releasing and re-acquiring in a loop while
    # another waits. Here the waiter comes first.
    lock = FairRLock()
    order: list[str] = []
    lock.acquire()
    saver = threading.Thread(target=lambda: (lock.acquire(), order.append("save"), lock.release()))
    saver.start()
    _queued(lock, 1)
    lock.release()
    with lock:
        order.append("edit")
    saver.join()
    assert order == ["save", "edit"]


def test_it_is_reentrant_and_only_its_holder_releases_it() -> None:
    lock = FairRLock()
    with lock, lock:
        pass
    with pytest.raises(RuntimeError, match="not held by this thread"):
        lock.release()
    lock.acquire()
    failed: list[BaseException] = []

    def other() -> None:
        try:
            lock.release()
        except RuntimeError as e:
            failed.append(e)

    t = threading.Thread(target=other)
    t.start()
    t.join()
    lock.release()
    assert failed
