"""The difficulty study: numbers per scene, parallel runs, statistics, standing, pictures, CLI."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cepb_annotate import cli

from cepb_annotate.synth import study
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.commands.study import compute
from cepb_annotate.core.model import Convention
from cepb_annotate.synth.generator import DEFAULT_THROW, Throw, generate_scene
from cepb_annotate.synth.study import jobs, packaged_stats, scene_chunk, scene_numbers, standing, summary
from cepb_annotate.synth.plot import COLOURS, histogram_png, nice_ticks

CATALOG = load_catalog()
CAVEAT = " (synthetic throws; the throw model is not calibrated to real trials)"
"""What every standing sentence says about itself."""


@pytest.mark.parametrize("subset", [1, 2, 3, 4], ids=lambda s: f"subset-{s}")
def test_scene_difficulty_is_one_plus_gamma_times_the_subsets_difficulties(subset):
    gamma, difficulty = scene_numbers(subset, 0, 0)
    total = sum(o.total for o in CATALOG.subset(subset))
    assert 0.0 <= gamma <= 0.5
    assert difficulty == pytest.approx((1 + gamma) * total, rel=1e-12)


def test_numbers_do_not_depend_on_workers_or_chunking():
    one = compute([1], 12, 7, workers=1)
    two = compute([1], 12, 7, workers=2)
    assert one.subsets[0].gammas == two.subsets[0].gammas
    assert one.subsets[0].gammas == tuple(scene_numbers(1, 7, i)[0] for i in range(12))
    assert not one.interrupted and one.subsets[0].complete


def test_chunks_cover_every_scene_once():
    work = jobs([1, "full"], 60, 3, 25)
    assert [(j[0], j[2], j[3]) for j in work] == [(1, 0, 25), (1, 25, 25), (1, 50, 10),
                                                  ("full", 0, 25), ("full", 25, 25), ("full", 50, 10)]
    assert scene_chunk((2, 3, 4, 2, DEFAULT_THROW))[2] == [scene_numbers(2, 3, 4), scene_numbers(2, 3, 5)]


def test_mean_gamma_is_stable_across_seeds_within_its_standard_error():
    a = compute([1], 40, 100, workers=1).subsets[0].gammas
    b = compute([1], 40, 200, workers=1).subsets[0].gammas
    se = math.sqrt(np.var(a, ddof=1) / len(a) + np.var(b, ddof=1) / len(b))
    assert abs(np.mean(a) - np.mean(b)) < 4 * se


def test_summary_by_hand():
    s = summary([1.0, 2.0, 3.0, 4.0])
    assert s["mean"] == 2.5
    assert s["sd"] == pytest.approx(math.sqrt(5 / 3))
    assert (s["p5"], s["p25"], s["p50"], s["p75"], s["p95"]) == pytest.approx((1.15, 1.75, 2.5, 3.25, 3.85))


# --- standing --------------------------------------------------------------------------


FAKE = {
    "convention": Convention().as_dict(),
    "subsets": {"1": {"gamma_quantiles": list(np.linspace(0.0, 0.5, 101))},
                "full": {"gamma_quantiles": list(np.linspace(0.2, 0.4, 101))}},
}


@pytest.mark.parametrize(
    "gamma, subset, expected",
    [
        (0.12, 1, "gamma = 0.12: more cluttered than 24 % of random subset-1 scenes" + CAVEAT),
        (0.25, 1, "gamma = 0.25: more cluttered than 50 % of random subset-1 scenes" + CAVEAT),
        (0.0, 1, "gamma = 0.00: more cluttered than 0 % of random subset-1 scenes" + CAVEAT),
        (0.5, 1, "gamma = 0.50: more cluttered than 100 % of random subset-1 scenes" + CAVEAT),
        (0.1, "full", "gamma = 0.10: more cluttered than 0 % of random full-set scenes" + CAVEAT),
        (0.35, "full", "gamma = 0.35: more cluttered than 75 % of random full-set scenes" + CAVEAT),
        (0.2, 3, None),
        (None, 1, None),
        (float("nan"), 1, None),
    ],
    ids=["a-quarter", "median", "least", "most", "below-every-scene", "full-set", "subset-not-studied",
         "gamma-unknown", "gamma-nan"],
)
def test_standing_sentence(monkeypatch, gamma, subset, expected):
    monkeypatch.setattr(study, "packaged_stats", lambda: FAKE)
    assert standing(gamma, subset) == expected


def test_standing_refuses_another_convention(monkeypatch):
    monkeypatch.setattr(study, "packaged_stats", lambda: FAKE)
    assert standing(0.2, 1, Convention(sigmoid="printed")) is None
    assert standing(0.2, 1, Convention(gamma="sum")) is None


def test_standing_holds_for_conventions_that_leave_gamma_alone(monkeypatch):
    monkeypatch.setattr(study, "packaged_stats", lambda: FAKE)
    expected = standing(0.2, 1)
    assert expected is not None
    assert standing(0.2, 1, Convention(weights="suction", time_clamp="none")) == expected


def test_packaged_statistics_cover_every_subset_with_sorted_quantiles():
    stats = packaged_stats()
    assert stats["convention"]["name"] == "cepb-2024" and not stats["interrupted"]
    assert set(stats["subsets"]) == {"1", "2", "3", "4", "full"}
    for key, entry in stats["subsets"].items():
        q = entry["gamma_quantiles"]
        assert len(q) == 101 and q == sorted(q) and 0.0 <= q[0] and q[-1] <= 0.5, key
        assert entry["scenes"] >= (200 if key == "full" else 1000)  # the full set's γ spreads far less
        assert entry["gamma"]["p5"] <= entry["gamma"]["p50"] <= entry["gamma"]["p95"]
    median = stats["subsets"]["1"]["gamma"]["p50"]
    assert standing(median, 1).endswith("than 50 % of random subset-1 scenes" + CAVEAT)
    assert stats["throw"] == DEFAULT_THROW.as_dict()


def test_standing_refuses_statistics_of_another_throw_model(monkeypatch):
    monkeypatch.setattr(study, "packaged_stats", lambda: {**FAKE, "throw": Throw(spread=0.5).as_dict()})
    assert standing(0.2, 1) is None


# --- the throw model -------------------------------------------------------------------


def test_a_larger_box_floor_gives_less_clutter():
    small = [scene_numbers(1, 4, i)[0] for i in range(12)]
    large = [scene_numbers(1, 4, i, throw=Throw(floor_mm=(560.0, 390.0)))[0] for i in range(12)]
    assert np.mean(large) < np.mean(small) - 0.05
    scene = generate_scene(1, 4, 0, catalog=CATALOG, throw=Throw(floor_mm=(560.0, 390.0)))
    assert scene.setup.box.floor == (560.0, 390.0) and scene.setup.box.rim == (580.0, 410.0)
    for obj in scene.objects:
        for part in obj.pose.parts:
            assert np.all(np.abs(obj.footprint_world(part.footprint)) <= (280 + 1e-6, 195 + 1e-6))


def test_no_slide_and_a_central_drop_keep_objects_near_the_centre():
    spread = Throw(spread=0.2, slide_steps=0)
    for i in range(3):
        scene = generate_scene(2, 9, i, catalog=CATALOG, throw=spread)
        assert scene.throw == spread
        fw, fh = scene.setup.box.floor
        for obj in scene.objects:
            # the centre's range shrinks to a fifth of what keeps the footprint on the floor
            assert abs(obj.x) <= 0.2 * fw / 2 + 1e-6 and abs(obj.y) <= 0.2 * fh / 2 + 1e-6


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--spread", "0"], "throw model: the spread is a share of the floor, above 0 and at most 1, got 0.0"),
        (["--floor", "20x300"], "throw model: a box floor is 50-2000 mm each way, got (20.0, 300.0)"),
        (["--landing-spots", "0"], "throw model: landing spots are 1-100, got 0"),
        (["--full-scenes", "0"], "--full-scenes must be between 1 and 1000000, got 0"),
    ],
    ids=["spread", "floor", "landing-spots", "full-scenes"],
)
def test_study_command_refuses_a_bad_throw_model(capsys, argv, message):
    assert cli.main(["study", "--subset", "1", "--scenes", "2", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_study_command_says_which_throw_model_it_used(tmp_path, capsys):
    assert cli.main(["study", "--subset", "1", "--scenes", "2", "--workers", "1", "--slide-mm", "10",
                     "-o", str(tmp_path)]) == 0
    assert "throw model: slide_mm 10.0" in capsys.readouterr().out
    stats = json.loads((tmp_path / "study_stats.json").read_text())
    assert stats["throw"] == {**DEFAULT_THROW.as_dict(), "slide_mm": 10.0}


# --- pictures --------------------------------------------------------------------------


@pytest.mark.parametrize("lo, hi", [(0, 1), (17.2, 31.9), (0.013, 0.47), (98.0, 131.0)],
                         ids=["unit", "subset-D", "gamma", "full-D"])
def test_ticks_are_round_evenly_spaced_and_in_range(lo, hi):
    ticks = nice_ticks(lo, hi)
    assert len(ticks) >= 3 and all(lo - 1e-9 <= t <= hi + 1e-9 for t in ticks)
    steps = np.diff(ticks)
    assert np.allclose(steps, steps[0])
    mantissa = steps[0] / 10 ** math.floor(math.log10(steps[0]))
    assert round(mantissa, 6) in (1.0, 2.0, 5.0)


def test_histogram_draws_each_series_in_its_colour():
    png = histogram_png([("subset 1", [1, 2, 2, 3]), ("subset 2", [3, 4, 4, 5])], title="t", xlabel="x")
    img = Image.open(io.BytesIO(png)).convert("RGB")
    assert img.size == (1000, 600)
    colours = {c for _, c in img.getcolors(1_000_000)}
    assert COLOURS[0] in colours and COLOURS[1] in colours


# --- the command -----------------------------------------------------------------------


def test_study_command_prints_statistics_and_writes_files(tmp_path, capsys):
    assert cli.main(["study", "--subset", "2", "--scenes", "6", "--workers", "1", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "clutter factor gamma" in out and "scene difficulty D" in out
    assert "6 scenes in" in out
    assert {p.name for p in tmp_path.iterdir()} == {"study_stats.json", "scenes.csv", "difficulty.png", "gamma.png"}
    rows = (tmp_path / "scenes.csv").read_text().splitlines()
    assert rows[0] == "subset,scene,gamma,difficulty" and len(rows) == 7


def test_study_command_refuses_zero_scenes(capsys):
    assert cli.main(["study", "--subset", "1", "--scenes", "0"]) == 2
    assert "--scenes must be between 1 and 1000000, got 0" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ctrl-c", "sigint-to-the-parent", "sigterm-to-the-parent"])
def test_ctrl_c_stops_the_workers_and_reports_partial_results(how):
    proc = subprocess.Popen(
        [sys.executable, "-m", "cepb_annotate", "study", "--subset", "1", "--scenes", "4000", "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    _wait_for_group(proc.pid, members=3)  # the command and its two workers are running
    time.sleep(1.0)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole group
    else:  # the parent alone: it must end its workers itself
        os.kill(proc.pid, signal.SIGINT if how == "sigint-to-the-parent" else signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert "Traceback" not in err and "Traceback" not in out
    assert "interrupted:" in err and "partial results follow" in err
    assert "subset" in out
    _wait_for_group(proc.pid, members=0)  # no worker is left


def test_ctrl_c_while_the_commands_load_is_one_line(monkeypatch, capsys):
    def interrupted() -> None:
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["study", "--subset", "1"]) == 130
    assert capsys.readouterr().err == "cepb-annotate: interrupted\n"


def _wait_for_group(pgid: int, *, members: int, timeout_s: float = 120.0) -> None:
    """Wait until the process group ``pgid`` has ``members`` processes (at least; 0: none
    left, zombies not counted) (a loaded machine may take many seconds to start Python
    and its workers)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        count = 0
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            count += int(fields[2]) == pgid and fields[0] != "Z"  # the fifth field of /proc/PID/stat: the group
        if (count >= members) if members else count == 0:
            return
        time.sleep(0.1)
    raise AssertionError(f"the study's processes did not number {members} within {timeout_s} s")
