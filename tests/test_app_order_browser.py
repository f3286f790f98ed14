"""The Depth tab's "Suggest order" in headless Chromium, as a user drives it: suggest,
see the pair's overlap on the photo, apply, undo, flip by Alt+Shift-clicking the overlap.
A screenshot of each step goes to ``tests/artifacts/``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import browser_harness as bh
from test_app_browser import BANANA, FIRST, SECOND, SOUP, H, W, offline, start  # noqa: F401 (fixtures)

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def banana_on_top() -> bytes:
    """The trial's photo: a red soup can, and a yellow banana lying over its corner."""
    from cepb_annotate.core.outlines import outline_to_geometry
    from cepb_annotate.core.raster import geometry_mask
    from cepb_annotate.formats.images import encode_png

    rng = np.random.default_rng(7)
    pixels = np.clip(185 + rng.normal(0, 6, (H, W, 1)), 0, 255).repeat(3, axis=2)
    for corners, colour in ((FIRST, (190, 40, 35)), (SECOND, (230, 200, 40))):
        m = geometry_mask(outline_to_geometry(((tuple((float(x), float(y)) for x, y in corners),),)), (H, W))
        pixels[m] = np.clip(np.array(colour) + rng.normal(0, 14, (int(m.sum()), 1)), 0, 255)
    return encode_png(pixels.astype(np.uint8))


def test_suggest_see_the_pair_apply_undo_and_flip_by_clicking(start: Any) -> None:  # noqa: F811 (the fixture)
    env, page = start((SOUP, FIRST, 1), (BANANA, SECOND, 2))  # the file: the soup can on top
    with env.lock:
        env.session.set_photo(1, banana_on_top())
        env.app.refresh(force=True)
    page.get_by_role("tab", name="Depth").click()
    page.get_by_role("button", name="Suggest order").click()
    bh.wait_for_text(page, "1 disagree")
    row = page.locator("tr[data-uid]").filter(has_text="opposite").first  # the pair's row
    assert BANANA in row.inner_text() and SOUP in row.inner_text()
    row.click()  # see the pair: its overlap is outlined on the photo
    page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/order/overlap'] != null")
    env.shot(page, "order_01_suggested")

    page.get_by_role("button", name="Apply the suggested order").click()
    env.wait(lambda: env.session.run.instance("2").depth < env.session.run.instance("1").depth)
    bh.wait_for_text(page, "Every pair that matters is sure and agrees")
    env.shot(page, "order_02_applied")

    page.get_by_role("tab", name="Annotate").click()
    page.get_by_role("button", name="Undo (Z)").click()  # Apply was one step
    env.wait(lambda: env.session.run.instance("1").depth < env.session.run.instance("2").depth)
    assert env.occluded(page, BANANA, "20 %") == "20 %"
    bh.wait_for_text(page, "Order: γ")

    version = env.session.version
    sx, sy = env.screen(page, 700, 600)  # inside both outlines
    page.keyboard.down("Alt")
    page.keyboard.down("Shift")
    page.mouse.click(sx, sy)
    page.keyboard.up("Shift")
    page.keyboard.up("Alt")
    env.wait(lambda: env.session.version != version)
    assert env.session.run.instance("2").depth < env.session.run.instance("1").depth
    page.wait_for_function("() => document.body.innerText.includes('20 %')")
    assert env.occluded(page, SOUP, "20 %") == "20 %" and env.occluded(page, BANANA, "0 %") == "0 %"
    env.shot(page, "order_03_flipped_by_click")
