"""The assist's second core: one worker thread beside the thread that asks for a proposal.

OpenCV's GrabCut, template matching and filters release the interpreter's lock, so on
the two-core machine a proposal's independent pieces of work (the two guided
segmentations, the coarse search's candidates, the refinement of the best few) share
both cores. Every result is the one the calling thread alone would compute: the same
calls on the same inputs, put back in their order (GrabCut seeds OpenCV's random
generator on the thread that runs it, and that generator is per thread).

The worker is made when first needed and kept. :func:`shared_map` never waits for the
worker to start: when it is busy (another tab's proposal, a guided segmentation) the
calling thread does all of the items itself. What :func:`beside` and
:func:`side_by_side` hand it waits for its turn: their results are awaited after the
work queued before them.

May import: the standard library.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

_T = TypeVar("_T")
_R = TypeVar("_R")
_POOL: list[ThreadPoolExecutor] = []
_LOCK = threading.Lock()
_IN_TURN = [0]


@contextlib.contextmanager
def in_turn() -> Iterator[None]:
    """Within it, every piece of work runs on the calling thread, in turn, as it is asked
    for (to check that the worker changes nothing but the time; process-wide)."""
    with _LOCK:
        _IN_TURN[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _IN_TURN[0] -= 1


def beside(fn: Callable[..., _T], *args: object) -> Future[_T]:
    """``fn(*args)`` started on the worker thread, to run beside what the calling thread
    does next (its result, or its exception, from :meth:`Future.result`); within
    :func:`in_turn`, run at once."""
    if _IN_TURN[0]:
        done: Future[_T] = Future()
        try:
            done.set_result(fn(*args))
        except BaseException as exc:  # handed on by result(), as the worker would
            done.set_exception(exc)
        return done
    with _LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="cepb-assist"))
        pool = _POOL[0]
    return pool.submit(fn, *args)


def side_by_side(fn: Callable[..., _T], calls: Sequence[tuple[object, ...]]) -> list[_T]:
    """``[fn(*a) for a in calls]``: all but the first on the worker thread while the
    calling thread runs the first."""
    if not calls:
        return []
    others = [beside(fn, *a) for a in calls[1:]]
    return [fn(*calls[0]), *(f.result() for f in others)]


def shared_map(fn: Callable[[_T], _R], items: Sequence[_T]) -> list[_R]:
    """``[fn(x) for x in items]``, the items taken in turn by the calling thread and, when
    it is free, the worker thread. The calling thread never waits for the worker to
    start: what the worker has not taken when the calling thread runs out of items, the
    calling thread has done; it then waits only for the item the worker is doing."""
    n = len(items)
    if n < 2 or _IN_TURN[0]:
        return [fn(x) for x in items]
    results: list[_R | None] = [None] * n
    taken = [0]
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                i = taken[0]
                taken[0] += 1
            if i >= n:
                return
            results[i] = fn(items[i])

    helper = beside(work)
    try:
        work()
    finally:
        if not helper.cancel():
            helper.result()  # the worker's item, or its exception
    out: list[_R] = []
    for r in results:
        assert r is not None
        out.append(r)
    return out
