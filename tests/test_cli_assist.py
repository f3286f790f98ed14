"""``cepb-annotate assist``: the JSON it prints and its located errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import shapely

from assist_scenes import CAMERA, FLOOR_MM, Placed, deepest, iou, render
from cepb_annotate import cli
from cepb_annotate.core.model import Image, Instance, Run, SceneFile
from cepb_annotate.formats.scene_file import scene_file_to_bytes

BOX = Placed(1, "flat", (150, 120), 20, FLOOR_MM, (200, 40, 40))
COVER = Placed(39, "flat", (200, 130), 10, FLOOR_MM - 60, (40, 60, 200))
INTRINSICS = f"{CAMERA.fx},{CAMERA.fy},{CAMERA.cx},{CAMERA.cy}"


@pytest.fixture()
def files(tmp_path: Path) -> dict[str, Path]:
    photo, depth = render([COVER, BOX])
    out = {"photo": tmp_path / "scene.png", "depth": tmp_path / "scene_depth.png", "scene": tmp_path / "scene.json"}
    out["photo"].write_bytes(cv2.imencode(".png", cv2.cvtColor(photo, cv2.COLOR_RGB2BGR))[1].tobytes())
    out["depth"].write_bytes(cv2.imencode(".png", depth)[1].tobytes())
    run = Run(image=Image(id=1, file_name="scene.png", width=320, height=240),
              instances=(Instance("1", "Laugh Out Loud Joke Book", COVER.outline, depth=1, catalog_id=39),))
    out["scene"].write_bytes(scene_file_to_bytes(SceneFile(runs=(run,))))
    return out


def _run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = cli.main(["assist", *map(str, args)])
    got = capsys.readouterr()
    return code, got.out, got.err


def _click() -> str:
    x, y = deepest(BOX.geometry.difference(COVER.geometry))
    return f"{x},{y}"


def test_the_json_proposal(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, files["photo"], "--object", "Cheez-it Cracker box", "--click", _click(),
                          "--depth", files["depth"], "--intrinsics", INTRINSICS, "--scene", files["scene"], "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) == {"object", "outline", "visible", "pose", "visible_only", "agreement", "confidence", "seconds",
                        "warnings"}
    assert doc["object"] == {"label": "Cheez-it Cracker box", "catalog_id": 1, "name": "Cheez-it Cracker box"}
    assert doc["pose"] == "flat" and doc["visible_only"] is False
    (part,) = doc["outline"]
    exterior = shapely.Polygon(part[0], part[1:])
    assert iou(exterior, BOX.geometry) >= 0.93
    visible = shapely.union_all([shapely.Polygon(p[0], p[1:]) for p in doc["visible"]])
    assert iou(visible, BOX.geometry.difference(COVER.geometry)) >= 0.85
    assert 0 < doc["confidence"] <= 1 and doc["seconds"] > 0 and doc["warnings"] == []


def test_text_output_and_a_label_outside_the_catalog(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, files["photo"], "--object", "1", "--click", _click(), "--depth", files["depth"],
                        "--intrinsics", INTRINSICS)
    assert code == 0 and out.startswith("Cheez-it Cracker box (#1): pose flat\n") and "agreement" in out
    code, out, _ = _run(capsys, files["photo"], "--object", "red box", "--click", _click(), "--json")
    doc = json.loads(out)
    assert code == 0 and doc["visible_only"] is True and doc["pose"] is None
    assert doc["object"] == {"label": "red box", "catalog_id": None, "name": None}
    assert any("not a catalog object" in w for w in doc["warnings"])


@pytest.mark.parametrize("extra,message", [
    (["--click", "400,10"], "--click 400,10: outside the 320x240 photo"),
    (["--click", "10,10", "--negative", "10,-3"], "--negative 10,-3: outside the 320x240 photo"),
    (["--click", "10,10", "--object", "99"], "no catalog object has id 99"),
    (["--click", "10,10", "--intrinsics", "1,2,3"], "intrinsics are FX,FY,CX,CY"),
])
def test_bad_input_exits_2_with_a_located_line(files: dict[str, Path], capsys: pytest.CaptureFixture[str],
                                               extra: list[str], message: str) -> None:
    args = ["--object", "1", *extra]
    code, out, err = _run(capsys, files["photo"], *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err


def test_a_depth_image_of_another_size_or_kind(files: dict[str, Path], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    small = tmp_path / "small.png"
    small.write_bytes(cv2.imencode(".png", np.full((120, 160), 600, np.uint16))[1].tobytes())
    code, _, err = _run(capsys, files["photo"], "--object", "1", "--click", "10,10", "--depth", small)
    assert code == 2 and f"{small}: the depth image is 160x120, {files['photo']} is 320x240" in err
    code, _, err = _run(capsys, files["photo"], "--object", "1", "--click", "10,10", "--depth", files["photo"])
    assert code == 2 and "a depth image has one channel, this one has 3" in err
    eight = tmp_path / "eight.png"
    eight.write_bytes(cv2.imencode(".png", np.zeros((240, 320), np.uint8))[1].tobytes())
    code, _, err = _run(capsys, files["photo"], "--object", "1", "--click", "10,10", "--depth", eight)
    assert code == 2 and "16 bits per pixel" in err
    code, _, err = _run(capsys, files["photo"], "--object", "1", "--click", "10,10", "--depth", files["scene"])
    assert code == 2 and "a depth image is a 16-bit PNG or TIFF" in err


def test_a_scene_of_another_photo_size(files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    other = tmp_path / "other.json"
    run = Run(image=Image(id=1, file_name="scene.png", width=640, height=480), instances=())
    other.write_bytes(scene_file_to_bytes(SceneFile(runs=(run,))))
    code, _, err = _run(capsys, files["photo"], "--object", "1", "--click", "10,10", "--scene", other)
    assert code == 2 and "its photo is 640x480" in err


def test_the_floor_corners_give_the_scale_without_depth(files: dict[str, Path], capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    from cepb_annotate.formats.scene_file import read_scene_file

    a, b = 390 * CAMERA.fx / FLOOR_MM / 2, 280 * CAMERA.fx / FLOOR_MM / 2  # box 42's floor, 600 mm away
    corners = [(round(x, 2), round(y, 2)) for x, y in ((160 - a, 120 - b), (160 + a, 120 - b), (160 + a, 120 + b),
                                                       (160 - a, 120 + b))]
    floor = ",".join(f"{v:.2f}" for c in corners for v in c)
    base = [files["photo"], "--object", "1", "--click", _click(), "--intrinsics", INTRINSICS, "--scene", files["scene"],
            "--json"]
    code, out, err = _run(capsys, *base, "--floor", floor)
    assert code == 0, err
    doc = json.loads(out)
    assert not any("estimated" in w for w in doc["warnings"])
    assert iou(shapely.Polygon(doc["outline"][0][0]), BOX.geometry) >= 0.9
    # The same corners marked in the scene file are used without --floor.
    scene = read_scene_file(files["scene"].read_bytes())
    marked = tmp_path / "marked.json"
    marked.write_bytes(scene_file_to_bytes(SceneFile(runs=(Run(**{**scene.runs[0].__dict__, "floor_corners": corners}),))))
    code, again, err = _run(capsys, *[marked if v == files["scene"] else v for v in base])
    assert code == 0, err
    assert json.loads(again)["outline"] == doc["outline"]
    # Bad corners: one located line, exit 2.
    code, _, err = _run(capsys, *base, "--floor", "1,2,3")
    assert code == 2
    assert "--floor" in err and "four corners" in err and "Traceback" not in err
    code, _, err = _run(capsys, *base, "--floor", "10,10,200,10,290,100,100,100")
    assert code == 2 and "--floor" in err and "do not fit" in err
