"""The assist's worker thread: the same results as the calling thread alone, in their
order, and a busy worker never blocks the calling thread."""

from __future__ import annotations

import threading

import pytest

from assist_scenes import CAMERA, FLOOR_MM, Placed, deepest, render
from cepb_annotate.assist import workers
from cepb_annotate.assist.propose import propose
from cepb_annotate.core.shape_table import load_shape_table

TABLE = load_shape_table()


def test_shared_map_gives_every_result_in_the_items_order() -> None:
    items = list(range(200))

    def square(x: int) -> tuple[int, int]:
        return x, x * x

    assert workers.shared_map(square, items) == [(x, x * x) for x in items]
    assert workers.shared_map(square, []) == [] and workers.shared_map(square, [3]) == [(3, 9)]


def test_shared_map_does_everything_itself_while_the_worker_is_busy() -> None:
    release = threading.Event()
    busy = workers.beside(release.wait, 60.0)
    try:
        got = workers.shared_map(lambda x: (x, threading.current_thread().name), list(range(50)))
        # Finished while the worker still waited: nothing was left to it.
        assert not busy.done()
        assert [x for x, _ in got] == list(range(50))
        assert {name for _, name in got} == {threading.current_thread().name}
    finally:
        release.set()
    assert busy.result() is True


def test_an_error_on_either_thread_reaches_the_caller() -> None:
    def fails_on_seven(x: int) -> int:
        if x == 7:
            raise ValueError("seven")
        return x

    with pytest.raises(ValueError, match="seven"):
        workers.shared_map(fails_on_seven, list(range(40)))
    with pytest.raises(ValueError, match="seven"):
        workers.side_by_side(fails_on_seven, [(1,), (7,)])
    with workers.in_turn(), pytest.raises(ValueError, match="seven"):
        workers.beside(fails_on_seven, 7).result()


def test_side_by_side_keeps_the_calls_order() -> None:
    assert workers.side_by_side(lambda a, b: a - b, [(5, 1), (1, 5), (2, 2)]) == [4, -4, 0]


def _same(a, b) -> bool:
    fields = ("outline", "visible", "pose", "visible_only", "agreement", "confidence", "warnings", "px_per_mm",
              "scale_source")
    return all(getattr(a, f) == getattr(b, f) for f in fields) and [
        (c.pose, c.outline, c.score) for c in a.candidates] == [(c.pose, c.outline, c.score) for c in b.candidates]


def test_a_proposal_without_depth_is_the_same_made_in_turn_or_on_both_threads() -> None:
    # A box partly under a bar, without depth: the first segmentation, its fit, the guided
    # segmentations and the coarse search's candidates run on both threads; in turn they
    # give the very same proposal.
    box = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
    bar = Placed(39, "flat", (200, 130), 10, FLOOR_MM - 60, (40, 60, 200))
    photo, _ = render([bar, box])
    visible = box.geometry.difference(bar.geometry)
    kw = dict(shape=TABLE.shape(1), clicks=[deepest(visible)], in_front=[bar.outline], camera=CAMERA)
    threaded = propose(photo, **kw)  # type: ignore[arg-type]
    with workers.in_turn():
        alone = propose(photo, **kw)  # type: ignore[arg-type]
    assert threaded.candidates and _same(threaded, alone)
