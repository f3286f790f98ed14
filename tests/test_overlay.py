"""The overlay picture: colours by occluded fraction, fills and holes, draw order, legend, size."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Image, Instance, Run
from cepb_annotate.core.colors import OCCLUSION_RAMP, UNMEASURED_COLOR, occlusion_color, occlusion_colors
from cepb_annotate.submission.overlay import FILL_OPACITY, HATCH_OPACITY, overlay_size, render_overlay
from cepb_annotate.core.scoring import score_run
from profiles import examples

GREY = 128
W, H = 1200, 800  # within [1024, 2400]: drawn at the photo's own size


def square(x0, y0, x1, y1):
    """An outline of one part: the axis-aligned rectangle, no holes."""
    return ((((x0, y0), (x1, y0), (x1, y1), (x0, y1)),),)


def blend(under, color, alpha=FILL_OPACITY):
    a = round(255 * alpha) / 255
    return tuple(u * (1 - a) + c * a for u, c in zip(under, color))


def render(instances, *, size=(W, H), outcomes=None):
    run = Run(image=Image(1, "trial.jpg", *size), instances=tuple(instances), outcomes=outcomes)
    report = score_run(run, load_catalog())
    photo = np.full((size[1], size[0], 3), GREY, dtype=np.uint8)
    return render_overlay(photo, run, report), report


def pixel(img, x, y):
    return tuple(int(v) for v in img[y, x])


def close(actual, expected, tol=2):
    return all(abs(a - e) <= tol for a, e in zip(actual, expected))


# --- the colour scale -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "x, expected",
    [(0.0, (0, 158, 115)), (0.5, (240, 228, 66)), (1.0, (190, 30, 45)), (-0.3, (0, 158, 115)), (7.0, (190, 30, 45)),
     (None, UNMEASURED_COLOR)],
    ids=["0 % is green", "50 % is yellow", "100 % is red", "below 0 clamps", "above 1 clamps", "unmeasured is grey"],
)
def test_occlusion_color_hits_the_ramp_anchors(x, expected):
    assert occlusion_color(x) == expected


def test_ramp_lightness_rises_to_yellow_and_ends_darker_than_it_starts():
    # Lightness (Rec. 709 luma of the sRGB values) tells the ends apart without red-green vision.
    x = np.linspace(0, 1, 101)
    luma = occlusion_colors(x).astype(float) @ [0.2126, 0.7152, 0.0722]
    assert [s for s, _ in OCCLUSION_RAMP] == [0.0, 0.5, 1.0]
    assert np.all(np.diff(luma[:51]) >= -1) and np.all(np.diff(luma[50:]) <= 1)
    assert luma[0] - luma[-1] > 40


@given(st.floats(0, 1), st.floats(0, 1))
@settings(max_examples=examples(60), deadline=None)
def test_ramp_is_continuous_and_vectorised_like_single_calls(a, b):
    ca, cb = np.array(occlusion_color(a), float), np.array(occlusion_color(b), float)
    # No jumps: at most 25 colour steps per percent of occlusion (the steepest is red leaving 0 near green).
    assert np.abs(ca - cb).max() <= 2500 * abs(a - b) + 1
    assert [tuple(c) for c in occlusion_colors([a, b])] == [occlusion_color(a), occlusion_color(b)]


# --- size -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "photo, expected",
    [((1200, 800), (1200, 800)), ((4000, 3000), (2400, 1800)), ((3000, 4000), (1800, 2400)),
     ((512, 256), (1024, 512)), ((2400, 10), (2400, 10))],
    ids=["kept within range", "large landscape shrunk", "large portrait shrunk", "small enlarged", "long side exactly max"],
)
def test_overlay_size_clamps_the_long_side(photo, expected):
    assert overlay_size(*photo) == expected


@given(st.integers(1, 9000), st.integers(1, 9000))
@settings(max_examples=examples(100), deadline=None)
def test_overlay_size_keeps_the_shape(w, h):
    ow, oh = overlay_size(w, h)
    assert 1024 <= max(ow, oh) <= 2400
    assert abs(ow * h - oh * w) <= w + h  # equal aspect up to rounding each side to a pixel


def test_rendered_picture_has_the_documented_size():
    img, _ = render([Instance("1", "Mug", square(10, 10, 200, 200))], size=(500, 300))
    assert img.shape == (614, 1024, 3) and img.dtype == np.uint8


# --- drawing ----------------------------------------------------------------------------------


def two_squares():
    front = Instance("1", "Cheez-it Cracker box", square(100, 100, 400, 400), depth=1)
    back = Instance("2", "Mug", square(250, 100, 550, 400), depth=2)  # half of it behind the front one
    return front, back


def hatched(img, x, y, color, under=(GREY,) * 3):
    """Around (x, y) the hatching: stripes of ``color`` over the photo, and between them
    the photo untouched (the object's own colour never mixes with the scale's)."""
    window = {tuple(int(v) for v in img[y + dy, x + dx]) for dy in range(12) for dx in range(12)}
    stripe = blend(under, color, alpha=HATCH_OPACITY)
    return any(close(p, stripe) for p in window) and tuple(under) in window


def test_fill_colour_follows_the_occluded_fraction():
    img, report = render(two_squares())
    x = {o.uid: o.occlusion for o in report.objects}
    assert x == pytest.approx({"1": 0.0, "2": 0.5})
    assert hatched(img, 120, 370, occlusion_color(0.0))  # front only
    assert hatched(img, 520, 370, occlusion_color(0.5))  # back only
    assert pixel(img, 700, 600) == (GREY,) * 3  # outside every outline


def test_front_most_is_drawn_last():
    img, _ = render(two_squares())
    back_then_front = blend(blend((GREY,) * 3, occlusion_color(0.5), alpha=HATCH_OPACITY), occlusion_color(0.0),
                            alpha=HATCH_OPACITY)
    window = {tuple(int(v) for v in img[370 + dy, 300 + dx]) for dy in range(12) for dx in range(12)}
    assert any(close(p, back_then_front) for p in window) and (GREY,) * 3 in window


def test_outline_is_drawn_in_the_objects_colour():
    img, _ = render(two_squares())
    # The coloured line runs along the edge x = 550 of the back square (its dark halo around it).
    assert close(pixel(img, 550, 380), occlusion_color(0.5), tol=3)


def test_holes_stay_unfilled_and_every_part_is_filled():
    ring = ((100, 100), (500, 100), (500, 500), (100, 500))
    hole = ((200, 200), (400, 200), (400, 400), (200, 400))
    donut = Instance("1", "Bowl", ((ring, hole), square(700, 100, 800, 200)[0]), depth=1)
    img, _ = render([donut])
    assert hatched(img, 120, 470, occlusion_color(0.0))
    assert hatched(img, 710, 180, occlusion_color(0.0))  # the second part
    assert pixel(img, 250, 380) == (GREY,) * 3  # inside the hole


def test_hidden_objects_are_not_drawn():
    hidden = Instance("9", "Dice", square(600, 500, 700, 600), depth=1, hidden=True)
    img, report = render([*two_squares(), hidden])
    assert [o.hidden for o in report.objects if o.uid == "9"] == [True]
    assert pixel(img, 620, 580) == (GREY,) * 3


def test_legend_box_sits_in_the_emptiest_corner():
    img, _ = render(two_squares())  # the outlines fill the top-left: the legend goes top-right
    paper = (250, 250, 248)
    legend = blend((GREY,) * 3, paper, alpha=232 / 255)
    assert close(pixel(img, W - 25, 25), legend, tol=3)
    assert pixel(img, 25, 25) == (GREY,) * 3
    # The colour bar shows both ends of the ramp inside the legend box.
    right_half = img[:, W // 2:].reshape(-1, 3)
    for end in (occlusion_color(0.0), occlusion_color(1.0)):
        assert (np.abs(right_half.astype(int) - end).max(axis=1) <= 2).any()


def test_labels_and_strings_from_files_are_drawn_as_text():
    nasty = Instance("1", "<img src=x onerror=alert(1)>", square(100, 100, 400, 400))
    img, report = render([nasty])
    assert report.objects[0].name is None  # not a catalog object: its label is drawn
    label_box = img[230:270, 150:350].reshape(-1, 3).astype(int)
    assert (label_box.sum(axis=1) > 700).any() and (label_box.sum(axis=1) < 120).any()  # white text on dark


def test_note_and_missing_score_still_render():
    front, back = two_squares()
    run = Run(image=Image(1, "trial.jpg", W, H), instances=(front, back))
    report = score_run(run, load_catalog())
    assert report.score is None
    base = np.full((H, W, 3), GREY, np.uint8)
    with_note = render_overlay(base, run, report, note="photo missing: drawn on a grey background")
    without = render_overlay(base, run, report)
    assert with_note.shape == without.shape and (with_note != without).any()


def test_legend_goes_where_it_covers_no_outline_when_every_corner_is_taken():
    from shapely.geometry import box

    from cepb_annotate.submission.overlay import _emptiest_corner

    shapes = {str(k): box(x, y, x + 400, y + 300) for k, (x, y) in enumerate(
        [(0, 0), (W - 400, 0), (0, H - 300), (W - 400, H - 300)])}  # an object in every corner
    x, y = _emptiest_corner(300, 200, (W, H), shapes, margin=10)
    legend = box(x, y, x + 300, y + 200)
    assert all(legend.intersection(s).area == 0 for s in shapes.values())
