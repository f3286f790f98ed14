"""Suite-wide setup: the Hypothesis profiles, and ``--shuffle SEED`` to run the tests in a
shuffled order (no test may rely on another's state or on the order they run in).

``--shuffle SEED`` shuffles the test files, then the tests inside each file, with that
seed (the same seed gives the same order, so a failure can be replayed; every
pytest-xdist worker gets the same order). The header line says which seed was used.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from typing import Any

import pytest

import profiles  # noqa: F401  (registers and loads the Hypothesis profiles)


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--shuffle", metavar="SEED", type=int, default=None,
        help="run the test files, and the tests in each file, in an order shuffled with this seed",
    )


def pytest_report_header(config: pytest.Config) -> str | None:
    seed = config.getoption("--shuffle")
    return None if seed is None else f"test order shuffled with --shuffle {seed}"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    seed = config.getoption("--shuffle")
    if seed is None:
        return
    rng = random.Random(seed)
    by_file: dict[str, list[pytest.Item]] = {}
    for item in items:
        by_file.setdefault(item.nodeid.split("::", 1)[0], []).append(item)
    files = sorted(by_file)
    rng.shuffle(files)
    shuffled: list[pytest.Item] = []
    for name in files:
        tests = by_file[name]
        rng.shuffle(tests)
        shuffled.extend(tests)
    items[:] = shuffled


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Headless Chromium for a module's browser tests (each test opens its own context)."""
    import browser_harness as bh

    bh.require_browser()
    with bh.chromium() as b:
        yield b
