"""The domain values refuse what would make a number silently wrong."""

from __future__ import annotations

import pytest

from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Convention, Image, Instance, Run, SceneFile

IMG = Image(1, "p.jpg", 640, 480)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Run(IMG, (Instance("1", "Mug"),), outcomes={"2": "placed"}),
         "image 'p.jpg': outcomes name objects that are not in the run: 2"),
        (lambda: Run(IMG, (Instance("1", "Mug"),), outcomes={"1": "picked"}),
         "image 'p.jpg': unknown outcome picked; use one of placed"),
        (lambda: Run(IMG, elapsed_s=float("nan")), "image 'p.jpg': elapsed time must be a finite number"),
        (lambda: Run(IMG, elapsed_s=-1.0), "image 'p.jpg': elapsed time must be a finite number"),
        (lambda: Run(IMG, stage="final"), "image 'p.jpg': stage must be one of clutter"),
        (lambda: Run(IMG, subset=5), "image 'p.jpg': subset must be 1, 2, 3, 4 or 'full'"),
        (lambda: Run(IMG, subset=True), "image 'p.jpg': subset must be 1, 2, 3, 4 or 'full'"),
        (lambda: Run(IMG, (Instance("1", "Mug"), Instance("1", "Bowl"))),
         "image 'p.jpg': instance uids must be unique within a run, repeated: 1"),
        (lambda: Instance("1", "Mug", depth=0), "depth rank must be an integer >= 1, got 0"),
        (lambda: SceneFile((Run(IMG), Run(IMG))), "image ids must be unique within a scene file, repeated: 1"),
        (lambda: Convention(sigmoid="flipped"), "convention sigmoid must be one of corrected, printed"),
    ],
    ids=["outcome for unknown uid", "unknown outcome", "NaN time", "negative time", "bad stage", "bad subset",
         "bool subset", "duplicate uid", "rank 0", "duplicate image id", "bad convention"],
)
def test_invalid_values_are_user_errors(make, message: str) -> None:
    with pytest.raises(CepbError) as caught:
        make()
    assert str(caught.value).startswith(message)


def test_convention_names_the_changed_options() -> None:
    assert Convention().name == "cepb-2024"
    assert Convention(weights="suction", time_clamp="none").name == "cepb-2024+weights=suction,time_clamp=none"


def test_atomic_write_gives_a_new_file_the_usual_mode_and_keeps_an_old_files(tmp_path) -> None:
    import os

    from cepb_annotate.core.errors import ExportError
    from cepb_annotate.formats.atomic import atomic_write

    umask = os.umask(0o022)
    try:
        new = atomic_write(tmp_path / "new.json", b"{}")
        assert new.read_bytes() == b"{}"
        assert os.stat(new).st_mode & 0o777 == 0o644
        os.chmod(new, 0o600)
        atomic_write(new, b"[]")
        assert new.read_bytes() == b"[]" and os.stat(new).st_mode & 0o777 == 0o600
        with pytest.raises(ExportError, match="refusing to overwrite an input file"):
            atomic_write(new, b"x", inputs=[new])
        assert new.read_bytes() == b"[]"
        assert [p.name for p in tmp_path.iterdir()] == ["new.json"]  # no temporary file left behind
    finally:
        os.umask(umask)


@pytest.mark.parametrize("uid,number", [("12", 12), ("0", 0), ("012", None), ("²", None), ("٣", None), ("a1", None),
                                        ("", None), ("-1", None)])
def test_a_uid_is_numeric_only_as_the_decimal_text_of_a_whole_number(uid: str, number: int | None) -> None:
    from cepb_annotate.core.model import numeric_uid

    assert numeric_uid(uid) == number


@pytest.mark.parametrize("value,expected", [
    (12, 12.0), ("12.5", 12.5), (" 3 ", 3.0), (0, 0.0),
    # typed with units, largest first, each once
    ("412 s", 412.0), ("12.5s", 12.5), ("20 sec", 20.0), ("1 min 35 s", 95.0), ("1m35s", 95.0), ("2 min", 120.0),
    ("1 h 2 min 3 s", 3723.0), ("1.5 minutes", 90.0), (" 7 Seconds ", 7.0),
    # as a stopwatch shows it: m:ss, h:mm:ss
    ("1:35", 95.0), ("0:07.5", 7.5), ("12:00", 720.0), ("1:02:03", 3723.0),
])
def test_a_duration_is_finite_seconds_at_least_zero(value: object, expected: float) -> None:
    from cepb_annotate.core.model import seconds

    assert seconds(value, "t") == expected


@pytest.mark.parametrize("value", [-1, "soon", float("nan"), float("inf"), None, [3],
                                   "1:75", "1:60:00", "1:5", "35 s 1 min", "1 s 2 s", "5 parsecs", "1 min 35", ":35", "1::35"])
def test_anything_else_is_no_duration(value: object) -> None:
    from cepb_annotate.core.model import seconds

    with pytest.raises(CepbError, match="t is a number of seconds"):
        seconds(value, "t")
