"""The suite runs from a clone alone: its fixtures are in the repository, with provenance."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import fixture_files

TESTS = Path(__file__).resolve().parent


def test_every_external_fixture_is_recorded_present_and_unmodified() -> None:
    recorded = fixture_files.recorded_checksums()
    on_disk = {p.name for p in fixture_files.EXTERNAL.iterdir() if p.name != "PROVENANCE.md"}
    assert recorded and set(recorded) == on_disk
    for name in recorded:
        fixture_files.external(name)


def test_a_missing_fixture_fails_rather_than_skips(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fixture_files, "EXTERNAL", tmp_path)
    with pytest.raises(fixture_files.MissingFixture, match="missing from this clone"):
        fixture_files.external("datumaro_coco_instances_val.json")
    (tmp_path / "datumaro_coco_instances_val.json").write_text("{}")
    with pytest.raises(fixture_files.MissingFixture, match=r"is not the copy PROVENANCE\.md records"):
        fixture_files.external("datumaro_coco_instances_val.json")


def test_no_test_reads_outside_the_repository() -> None:
    # A newcomer's clone has nothing beside it: a path climbing out of the repository
    # (``parents[2]``, the directory beside the clone) would make a test skip or fail
    # there. The pattern spells that directory's name with a class so this file does not
    # match itself.
    outside = re.compile(r"parents\[[2-9]\]|\.\./sh[a]red|/work/sh[a]red|\"sh[a]red\" /")
    offenders = [
        f"{path.name}:{n}"
        for path in sorted(TESTS.glob("*.py")) if path.name != Path(__file__).name
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
        if outside.search(line)
    ]
    assert offenders == []
