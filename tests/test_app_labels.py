"""Labels of the photo view: short names, placed on what shows, none on top of another."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from cepb_annotate.view.labels import label_text, layout_labels, short_name


@pytest.mark.parametrize("name, expected", [
    ("Mug", "Mug"),
    ("Small Clamp", "Small Clamp"),
    ("Cheez-it Cracker box", "Cheez-it Cracker…"),
    ("French's Mustard bottle", "French's Mustard…"),
    ("Starkist Tuna Fish can", "Starkist Tuna…"),
    ("Supercalifragilisticexpialidocious", "Supercalifragili…"),
], ids=["short", "exactly-fits", "cut-after-word", "apostrophe", "three-words", "one-long-word"])
def test_long_names_are_cut_after_a_whole_word(name: str, expected: str) -> None:
    assert short_name(name) == expected
    assert label_text(3, name, "34 %") == f"#3 {expected} 34 %"


def square(x0: float, y0: float, side: float) -> tuple:
    return (((x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side)),),


def drawing(uid: str, rank: int, outline: tuple, *, selected: bool = False) -> SimpleNamespace:
    return SimpleNamespace(uid=uid, rank=rank, name=f"Object {uid}", state="0 %", selected=selected,
                           label_at=(outline[0][0][0][0], outline[0][0][0][1]))


def test_a_label_sits_on_the_visible_part_of_its_object() -> None:
    front, back = square(0, 0, 100), square(50, 0, 100)  # the back one shows only x in 100..150
    drawings = (drawing("b", 2, back), drawing("f", 1, front))  # back to front, as drawn
    placed = {p.uid: p for p in layout_labels(drawings, {"b": back, "f": front}, photo_side=100)}
    assert 100 < placed["b"].at[0] < 150
    assert 0 < placed["f"].at[0] < 100


def test_a_label_overlapping_one_in_front_is_left_out_unless_selected() -> None:
    a, b = square(0, 0, 100), square(2, 2, 100)  # almost the same place: the labels collide
    outlines = {"a": a, "b": b}
    shown = {p.uid: p.shown for p in layout_labels((drawing("b", 2, b), drawing("a", 1, a)), outlines, 4000)}
    assert shown == {"a": True, "b": False}
    chosen = (drawing("b", 2, b, selected=True), drawing("a", 1, a))
    placed = {p.uid: p for p in layout_labels(chosen, outlines, 4000)}
    # The selected one claims the spot; the one in front moves to a free spot of its own.
    assert placed["b"].shown and placed["a"].shown
    assert abs(placed["a"].at[1] - placed["b"].at[1]) >= 15.0 * 4  # a label's height apart


def test_on_the_sample_every_object_keeps_a_label_on_what_shows_of_it_and_none_overlap() -> None:
    """The documented rule on the bundled sample, nothing selected: each label sits on the
    visible part of its object, no two overlap, and here none has to be left out."""
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.occlusion import outline_to_geometry
    from cepb_annotate.formats.inputs import read_input
    from cepb_annotate.formats.resources import sample
    from cepb_annotate.session.session import Session
    from cepb_annotate.view import labels, scene
    from shapely import Point
    from shapely.ops import unary_union

    catalog = load_catalog()
    result = read_input(sample("subset1_scene.json").read_bytes(), name="subset1_scene.json", catalog=catalog)
    s = Session(result.scene_file, catalog=catalog)
    drawn = scene.session_drawing(s).instances
    outlines = {i.uid: i.outline for i in s.run.instances}
    placed = labels.layout_labels(drawn, outlines, 1280)
    assert all(p.shown for p in placed)
    rank = {d.uid: d.rank for d in drawn}
    scale = 1280 / labels.FIT_SCREEN_SIDE
    boxes = []
    for p in placed:
        in_front = [outline_to_geometry(outlines[u]) for u in outlines if rank[u] < rank[p.uid]]
        visible = outline_to_geometry(outlines[p.uid]).difference(unary_union(in_front) if in_front else Point())
        assert visible.contains(Point(p.at)), p
        half_w = (len(p.text) * labels.CHAR_WIDTH + labels.LABEL_PADDING) * scale / 2
        half_h = labels.LABEL_HEIGHT * scale / 2
        boxes.append((p.at[0] - half_w, p.at[1] - half_h, p.at[0] + half_w, p.at[1] + half_h))
    for k, a in enumerate(boxes):
        for b in boxes[k + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)


def test_far_apart_objects_all_keep_their_labels() -> None:
    outlines = {str(k): square(300 * k, 0, 100) for k in range(5)}
    drawings = tuple(drawing(str(k), k + 1, outlines[str(k)]) for k in reversed(range(5)))
    placed = layout_labels(drawings, outlines, photo_side=1500)
    assert [p.uid for p in placed] == ["4", "3", "2", "1", "0"]  # in the order given
    assert all(p.shown for p in placed)
