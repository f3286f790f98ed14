"""The whole job on the bundled sample, as a new user does it, driving only the page.

Blank photo → ten outlines → outcomes → details → bundle: every step is a click or a
key at what the page shows (the test reads the sample's ground truth only to know
where the objects are, as a user sees them on the photo). It counts the clicks of each
stage and the keys, writes them with whether the downloaded bundle validates to
``tests/artifacts/walkthrough.json``, and keeps a screenshot of each stage there.
"""

from __future__ import annotations

import io
import json
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
import shapely

import browser_harness as bh
import test_app_browser as base
from test_app_browser import ARTIFACTS, Env

offline = base.offline
"""The fixtures of the browser tests: one Chromium per module, a fresh context per test."""

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.walkthrough]

TYPED = {  # what the user types in Find object for each object of the sample
    "French's Mustard bottle": "mustard", "Tomato Soup can": "tomato", "Small Clamp": "clamp", "Mug": "mug",
    "Cheez-it Cracker box": "cheez", "Foam Brick": "brick", "Meat can": "meat", "Plastic banana": "banana",
    "Starkist Tuna Fish can": "tuna", "Scissors": "scissors",
}
FAILED = {"Small Clamp": "3", "Scissors": "4"}  # grasp failed, dropped: marked by key after "all placed"


class Counter:
    """The user's clicks per stage and key presses (a typed character is a key)."""

    def __init__(self) -> None:
        self.clicks = {"outline": 0, "outcomes": 0, "details": 0}
        self.keys = 0
        self.stage = "outline"

    def click(self, locator: Any) -> None:
        locator.click()
        self.clicks[self.stage] += 1

    def type(self, page: Any, text: str) -> None:
        page.keyboard.type(text)
        self.keys += len(text)

    def press(self, page: Any, key: str) -> None:
        page.keyboard.press(key)
        self.keys += 1


def clicks_of(outline: Any, tolerance_px: float = 2.5, spacing_px: float = 22.0) -> list[tuple[float, float]]:
    """The points a user clicks for an outline: its corners (simplified by a few pixels),
    never two within ``spacing_px`` (a click that near the first point would close it)."""
    ring = shapely.Polygon(outline[0][0]).simplify(tolerance_px)
    out: list[tuple[float, float]] = []
    for x, y in list(ring.exterior.coords)[:-1]:
        if all((x - a) ** 2 + (y - b) ** 2 > spacing_px ** 2 for a, b in out):
            out.append((float(x), float(y)))
    return out


@pytest.fixture
def sample_env(tmp_path: Path, offline: Any) -> Any:
    from cepb_annotate.core.model import Image, Run, SceneFile
    from cepb_annotate.formats.images import photo_size
    from cepb_annotate.formats.resources import sample

    photo = sample("subset1_scene.jpg").read_bytes()
    width, height = photo_size(photo, name="subset1_scene.jpg")
    scene = SceneFile(runs=(Run(Image(1, "subset1_scene.jpg", width, height), subset=1),))
    env = Env(tmp_path, scene=scene, photos={1: photo})
    yield env, env.open(offline.context)
    env.stop()


def test_walkthrough_blank_photo_to_a_valid_bundle(sample_env: Any) -> None:
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.formats.inputs import read_input
    from cepb_annotate.formats.resources import sample
    from cepb_annotate.submission.bundle import validate_submission

    env, page = sample_env
    user = Counter()
    truth = read_input(sample("subset1_scene.json").read_bytes(), name="subset1_scene.json",
                       catalog=load_catalog()).scene_file.runs[0]
    bh.wait_for_text(page, "Start here")
    env.shot(page, "walkthrough_1_blank")

    # The view stays where it was fitted: where each photo pixel shows is worked out once.
    camera = bh.settled_camera(env.server, env.clients[id(page)])
    box = page.locator("canvas").first.bounding_box()

    def click_photo(x: float, y: float) -> None:
        version = env.session.version
        page.mouse.click(*bh.pixel_to_screen(camera, env.app.drawer.frame.to_world([(x, y)])[0], box))
        user.clicks["outline"] += 1
        env.wait(lambda: env.session.version != version)

    # Ten outlines, top of the pile first (each new object goes behind the ones before).
    for inst in sorted(truth.instances, key=lambda i: i.depth):
        user.click(bh.gui_input(page, "Find object"))
        user.type(page, TYPED[inst.label])
        env.wait(lambda inst=inst: env.session.draft == () and env.session.draft_object == inst.catalog_id)
        points = clicks_of(inst.outline)
        for x, y in points:
            click_photo(x, y)
        click_photo(*points[0])  # the first point again closes the outline
        env.wait(lambda: env.session.draft is None)
    env.wait(lambda: len(env.session.run.instances) == 10)
    assert [i.label for i in sorted(env.session.run.instances, key=lambda i: i.depth)] == [
        i.label for i in sorted(truth.instances, key=lambda i: i.depth)]
    env.shot(page, "walkthrough_2_outlined")

    # Outcomes: every object placed in one click, then the failures, each a row click and a key.
    user.stage = "outcomes"
    user.click(page.get_by_role("button", name="Every object without an outcome: placed"))
    env.wait(lambda: len(env.session.run.outcomes or {}) == 10)
    for name, key in FAILED.items():
        user.click(page.locator("tr[data-uid]", has_text=name).first.locator("td").nth(1))
        env.wait(lambda name=name: env.session.selected_instance is not None
                 and env.session.selected_instance.label == name)
        user.press(page, key)
    env.wait(lambda: sorted(v for v in env.session.run.outcomes.values() if v != "placed")
             == ["dropped", "grasp_failed"])
    env.shot(page, "walkthrough_3_outcomes")

    # Details: the Files tab, the first required field, then Tab from field to field.
    user.stage = "details"
    user.click(page.get_by_role("tab", name="Files"))
    from cepb_annotate.core.model import REQUIRED_SUBMISSION_FIELDS, SUBMISSION_FIELDS

    order = list(SUBMISSION_FIELDS)
    first = order.index(REQUIRED_SUBMISSION_FIELDS[0])
    user.click(bh.gui_input(page, "robot model (needed)"))
    for key in order[first:]:
        if key in REQUIRED_SUBMISSION_FIELDS:
            user.type(page, "https://example.org/trial.mp4" if key == "video" else f"our {key.replace('_', ' ')}")
        if key != order[-1]:
            user.press(page, "Tab")
        if key in REQUIRED_SUBMISSION_FIELDS:  # the panel redraws when a value arrives: type on once it has
            env.wait(lambda key=key: bool(env.session.scene_file.details.get(key)))
    env.wait(lambda: all(env.session.scene_file.details.get(k) for k in REQUIRED_SUBMISSION_FIELDS), timeout_s=20)
    user.click(page.get_by_role("tab", name="Run"))
    user.click(bh.gui_input(page, "Stage"))
    user.click(page.get_by_role("option", name="Stage 1, final phase test (Clutter)"))
    env.wait(lambda: env.session.run.stage == "clutter")
    user.click(page.get_by_role("tab", name="Files"))
    bh.wait_for_text(page, "Ready:")
    env.shot(page, "walkthrough_4_details")

    # The bundle: one click on the (now green) button.
    with page.expect_download() as download:
        user.click(page.get_by_role("button", name="Download submission bundle"))
    with zipfile.ZipFile(io.BytesIO(Path(download.value.path()).read_bytes())) as zf:
        submission = json.loads(zf.read("submission.json"))
    try:
        validate_submission(submission)
        valid = True
    except Exception:
        valid = False
    time.sleep(0.5)
    env.shot(page, "walkthrough_5_bundle")
    figures = {"clicks": dict(user.clicks), "keys": user.keys, "bundle_valid": valid}
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / "walkthrough.json").write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    assert valid
    assert user.clicks["outcomes"] + user.clicks["details"] < 40, figures
