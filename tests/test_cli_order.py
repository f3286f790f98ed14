"""``cepb-annotate order``: the JSON shape, pictures found beside the scene, --apply, and
located errors for the user's mistakes (never a traceback, never the input overwritten)."""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image as PILImage

from cepb_annotate import cli
from cepb_annotate.core.model import Image, Run, SceneFile
from cepb_annotate.formats.scene_file import read_scene_file, scene_file_to_bytes

from order_scenes import H, W, two_objects


def png(pixels: np.ndarray) -> bytes:
    buf = io.BytesIO()
    PILImage.fromarray(pixels).save(buf, format="PNG")
    return buf.getvalue()


def depth_png(depth: np.ndarray) -> bytes:
    return png(depth.astype(np.uint16))


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    """A trial whose photo and depth image show a in front, while the file says b is."""
    instances, rgb, dep = two_objects("a")
    assert rgb is not None and dep is not None
    run = Run(Image(1, "trial.png", W, H), (dataclasses.replace(instances[0], depth=2, catalog_id=10),
                                            dataclasses.replace(instances[1], depth=1, catalog_id=13)))
    path = tmp_path / "trial.json"
    path.write_bytes(scene_file_to_bytes(SceneFile(runs=(run,))))
    (tmp_path / "trial.png").write_bytes(png(rgb))
    (tmp_path / "trial_depth.png").write_bytes(depth_png(dep))
    return path


def uids(path: Path) -> list[dict[str, str]]:
    """Per trial, ``a`` (the Mug) and ``b`` (the Bowl) -> the uids the scene file gave them."""
    return [{{10: "a", 13: "b"}[i.catalog_id or 0]: i.uid for i in run.instances}
            for run in read_scene_file(path.read_bytes(), source=path.name).runs]


def order(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = cli.main(["order", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_shape_with_pictures_found_beside_the_scene(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = order(capsys, scene, "--json")
    assert (code, err) == (0, "")
    (trial,) = json.loads(out)["trials"]
    assert trial["image"] == "trial.png"
    assert trial["cues"] == ["depth", "appearance", "edges"]
    (pair,) = trial["pairs"]
    (u,) = uids(scene)
    assert {k: pair[k] for k in ("front", "back", "cue", "matters", "agrees_with_file")} == {
        "front": u["a"], "back": u["b"], "cue": "depth", "matters": True, "agrees_with_file": False}
    assert 0.9 < pair["confidence"] <= 1.0
    assert trial["ranks"] == {u["a"]: 1, u["b"]: 2}
    assert trial["unsure"] == []
    assert trial["gamma_range"] == [trial["gamma"], trial["gamma"]]
    assert trial["file"]["disagreeing"] == [[u["a"], u["b"]]]
    assert trial["file"]["gamma"] != trial["gamma"]


def test_text_report_names_the_disagreeing_pair_and_the_range(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = order(capsys, scene, "--unsure-below", "1.0")
    assert code == 0
    assert "Trial 1: trial.png (cues: depth, appearance, edges)" in out
    assert "1 unsure, 1 disagree with the file" in out
    (u,) = uids(scene)
    assert f"Mug (uid {u['a']}) in front of Bowl (uid {u['b']}): confidence" in out and "the file says the opposite" in out
    assert "if the unsure pair flips)" in out


def test_photo_alone_and_depth_alone(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = order(capsys, scene, "--json", "--no-depth")
    assert json.loads(out)["trials"][0]["cues"] == ["appearance", "edges"]
    (scene.parent / "trial.png").rename(scene.parent / "elsewhere.png")
    _, out, _ = order(capsys, scene, "--json")
    (trial,) = json.loads(out)["trials"]
    assert trial["cues"] == ["depth"] and trial["pairs"][0]["front"] == uids(scene)[0]["a"]
    code, out, _ = order(capsys, scene, "--json", "--photo", scene.parent / "elsewhere.png", "--no-depth")
    assert code == 0 and json.loads(out)["trials"][0]["cues"] == ["appearance", "edges"]


def test_apply_writes_the_suggested_ranks_and_never_the_input(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = scene.read_bytes()
    out_path = scene.parent / "ordered.json"
    code, out, err = order(capsys, scene, "--apply", "-o", out_path)
    assert (code, err) == (0, "")
    assert f"wrote {out_path} with the suggested ranks" in out
    assert scene.read_bytes() == before
    (run,) = read_scene_file(out_path.read_bytes(), source="ordered.json").runs
    assert {i.catalog_id: i.depth for i in run.instances} == {10: 1, 13: 2}
    code, _, err = order(capsys, scene, "--apply", "-o", scene)
    assert code == 2 and "refusing to overwrite an input file" in err and len(err.splitlines()) == 1
    assert scene.read_bytes() == before


@pytest.mark.parametrize("args,message", [
    (["--apply"], "--apply: needs -o OUT"),
    (["-o", "x.json"], "-o: writes only with --apply"),
    (["--unsure-below", "2"], "--unsure-below: a confidence is between 0 and 1"),
    (["--depth", "missing_depth.png"], "missing_depth.png"),
    (["--no-depth", "--depth", "d.png"], "give either --depth or --no-depth"),
])
def test_user_mistakes_are_one_located_line(scene: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                                            message: str) -> None:
    code, out, err = order(capsys, scene, *args)
    assert code == 2 and out == ""
    assert err.startswith("cepb-annotate order: error: ") and message in err and len(err.splitlines()) == 1


def test_pictures_of_the_wrong_size_are_refused_with_both_sizes(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    small = scene.parent / "small_depth.png"
    small.write_bytes(depth_png(np.full((10, 20), 500.0)))
    code, _, err = order(capsys, scene, "--depth", small)
    assert code == 2
    assert "small_depth.png: the depth image is 20 x 10 px, but the file's image 'trial.png' is 160 x 120" in err
    rgb_depth = scene.parent / "colour_depth.png"
    rgb_depth.write_bytes(png(np.zeros((H, W, 3), np.uint8)))
    code, _, err = order(capsys, scene, "--depth", rgb_depth)
    assert code == 2 and "colour_depth.png: a depth image has one channel" in err


def test_a_trial_without_pictures_keeps_its_order_and_says_so(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("trial.png", "trial_depth.png"):
        (scene.parent / name).unlink()
    code, out, err = order(capsys, scene, "--json")
    assert code == 0
    assert "trial.png: neither its photo nor a depth image was found" in err
    (trial,) = json.loads(out)["trials"]
    assert trial["cues"] == [] and trial["pairs"][0]["cue"] == "none"
    (u,) = uids(scene)
    assert trial["ranks"] == {u["b"]: 1, u["a"]: 2}  # the file's order, kept
    assert trial["unsure"] == [[u["b"], u["a"]]]


def test_several_trials_match_depth_images_by_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = []
    for k, front in enumerate(("a", "b"), 1):
        instances, rgb, dep = two_objects(front)
        assert rgb is not None and dep is not None
        runs.append(Run(Image(k, f"t{k}.png", W, H), tuple(dataclasses.replace(i, catalog_id=(10, 13)[n])
                                                           for n, i in enumerate(instances))))
        (tmp_path / "photos").mkdir(exist_ok=True)
        (tmp_path / "photos" / f"t{k}.png").write_bytes(png(rgb))
        (tmp_path / "photos" / f"t{k}_depth.png").write_bytes(depth_png(dep))
    path = tmp_path / "two.json"
    path.write_bytes(scene_file_to_bytes(SceneFile(runs=tuple(runs))))
    photos = tmp_path / "photos"
    code, out, err = order(capsys, path, "--json", "--photo", photos / "t1.png", "--photo", photos / "t2.png",
                           "--depth", photos / "t2_depth.png", "--depth", photos / "t1_depth.png")
    assert (code, err) == (0, "")
    fronts = [t["pairs"][0]["front"] for t in json.loads(out)["trials"]]
    assert fronts == [u[front] for u, front in zip(uids(path), ("a", "b"))]
    stray = photos / "other.png"
    stray.write_bytes(depth_png(np.full((H, W), 500.0)))
    code, _, err = order(capsys, path, "--depth", stray, "--depth", photos / "t1_depth.png")
    assert code == 2 and "the depth image" in err and "matches no photo of the file" in err


def test_check_warns_when_the_file_disagrees_with_confident_evidence(scene: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["check", str(scene), "--photo", str(scene.parent / "trial.png"),
                     "--depth", str(scene.parent / "trial_depth.png")])
    out = capsys.readouterr().out
    (u,) = uids(scene)
    assert code == 0
    assert (f"warning: the depth order disagrees with the pictures: Mug (uid {u['a']}) is in front of "
            f"Bowl (uid {u['b']}) (confidence") in out
    cli.main(["check", str(scene)])  # without pictures: nothing to compare with
    assert "disagrees with the pictures" not in capsys.readouterr().out
