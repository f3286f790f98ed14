"""Vision in headless Chromium: the bundled Vision sample opened, a configuration chosen
from its row and by key, a vertex of the labelled outline dragged, the IoU and the result
changing on the page."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

import browser_harness as bh
from cepb_annotate.core.model import filed_photos
from cepb_annotate.core.vision import prediction_iou
from cepb_annotate.formats.scene_file import read_scene_file
from test_app_browser import Env, offline  # noqa: F401 (fixture)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


@pytest.fixture
def sample(tmp_path: Path, offline: Any) -> Iterator[tuple[Env, Any]]:  # noqa: F811 (the fixture above)
    """A server on the bundled Vision sample (its scene file and photos), and a tab on it."""
    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    photos = {r.image.id: (SAMPLES / r.image.file_name).read_bytes() for r in filed_photos(scene)}
    env = Env(tmp_path, scene=scene, photos=photos)
    try:
        yield env, env.open(offline.context)
    finally:
        env.stop()


def _row(page: Any, attempt: int) -> list[str]:
    """The cells of one row of the Vision tab's table, as the page shows them."""
    return page.evaluate(
        """n => { for (const row of document.querySelectorAll('tr[data-uid]')) {
               const cells = [...row.querySelectorAll('td')].map(c => c.innerText.trim());
               if (cells[0] === String(n)) return cells; }
             return null; }""", attempt)


def test_a_vertex_drag_on_a_vision_photo_flips_its_result_on_the_page(sample: tuple[Env, Any]) -> None:
    env, page = sample
    page.get_by_role("tab", name="Vision").click()
    bh.wait_for_text(page, "Score s")
    assert _row(page, 13)[3:] == ["0.665", "mask", "fail: IoU ≤ 0.75"]  # the sample's tuna can, upright
    page.locator("tr[data-uid]", has_text="Starkist Tuna Fish can").first.click()  # row 13 shows its photo
    env.wait(lambda: env.session.run.image.file_name.endswith("07_upright.jpg"))
    bh.close_notices(page)
    page.keyboard.press("j")  # the next configuration: the tuna can lying
    env.wait(lambda: env.session.run.image.file_name.endswith("07_lying.jpg"))
    for _ in range(13):  # back to the first configuration, the cracker box lying flat
        page.keyboard.press("k")
    env.wait(lambda: env.session.run.image.file_name.endswith("01_flat.jpg"))
    env.wait(lambda: env.session.selected is not None)
    bh.wait_for_text(page, "01_flat.jpg: IoU 0.900 (mask) pass")
    assert _row(page, 1)[3:] == ["0.900", "mask", "pass"]
    # The vertex farthest from the centre dragged outwards, far enough for the IoU with the
    # prediction to fall to 0.75 or less (worked out with the scoring rule beforehand).
    with env.lock:
        inst = env.session.run.instances[0]
        prediction = env.session.scene_file.vision_trials[0].views[0].prediction
    ring = np.asarray(inst.outline[0][0])
    centre = ring.mean(axis=0)
    k = int(np.argmax(np.hypot(*(ring - centre).T)))
    for factor in (0.3, 0.5, 0.8, 1.2):
        target = ring[k] + factor * (ring[k] - centre)
        moved = tuple(tuple(p) for p in np.vstack([ring[:k], target, ring[k + 1:]]))
        expected, _ = prediction_iou(((moved,),), prediction)
        if expected < 0.7:
            break
    assert expected < 0.7
    sx, sy = env.screen(page, *ring[k])
    tx, ty = env.screen(page, *target)
    page.mouse.move(sx, sy)
    page.mouse.down()
    page.mouse.move(tx, ty, steps=8)
    page.mouse.up()
    env.wait(lambda: not np.allclose(env.session.run.instances[0].outline[0][0][k], ring[k], atol=3.0))
    page.wait_for_function("() => !document.body.innerText.includes('01_flat.jpg: IoU 0.900')")
    bh.wait_for_text(page, "(mask) fail: IoU ≤ 0.75")
    cells = _row(page, 1)
    assert cells[4:] == ["mask", "fail: IoU ≤ 0.75"] and float(cells[3]) == pytest.approx(expected, abs=0.02)
    assert re.search(r"01_flat\.jpg: IoU 0\.\d{3} \(mask\) fail", page.evaluate("() => document.body.innerText"))
    env.shot(page, "vision_dragged")
    page.keyboard.press("z")  # undo: the sample's own outline and number again
    bh.wait_for_text(page, "01_flat.jpg: IoU 0.900 (mask) pass")
    assert _row(page, 1)[3:] == ["0.900", "mask", "pass"]


def test_predictions_uploaded_in_the_vision_tab_fill_its_table(tmp_path: Path, offline: Any) -> None:  # noqa: F811
    import dataclasses

    scene = read_scene_file((SAMPLES / "vision_subset1.json").read_bytes())
    trial = scene.vision_trials[0]
    bare = dataclasses.replace(trial, views=tuple(dataclasses.replace(v, prediction=None) for v in trial.views))
    scene = dataclasses.replace(scene, phase_trials=(bare,))
    photos = {r.image.id: (SAMPLES / r.image.file_name).read_bytes() for r in filed_photos(scene)}
    env = Env(tmp_path, scene=scene, photos=photos)
    try:
        page = env.open(offline.context)
        page.get_by_role("tab", name="Vision").click()
        bh.wait_for_text(page, "Score s")
        assert _row(page, 1)[3:] == ["—", "", "fail: no prediction"]
        page.get_by_text("Predictions", exact=True).click()  # open the folder
        upload = page.locator("xpath=//button[contains(., 'Load predictions')]/ancestor::div[1]//input[@type='file']")
        if upload.count() == 0:
            upload = page.locator("input[type=file]").last
        upload.first.set_input_files(str(SAMPLES / "vision_subset1_predictions.json"))
        bh.wait_for_text(page, "17 of 20 configurations have a prediction of their object")
        assert _row(page, 1)[3:] == ["0.900", "mask", "pass"]
        assert _row(page, 13)[3:] == ["0.665", "mask", "fail: IoU ≤ 0.75"]
        bh.wait_for_text(page, "detected 16 of 20")
        page.wait_for_function("() => window.__viserMutable.nodeRefFromName['/vision/prediction'] != null")
        env.shot(page, "vision_predictions_loaded")
    finally:
        env.stop()
