"""`cepb-annotate serve` as a user runs it: edit in the browser, the process is killed
(SIGKILL, no chance to save), serve again on the same session: the work is all there,
undo history included."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import browser_harness as bh

pytestmark = [pytest.mark.browser, pytest.mark.slow]

URL = re.compile(r"open (http://127\.0\.0\.1:\d+/)")


def serve(photo: Path, session: Path, tmp: Path, *extra: str) -> tuple[subprocess.Popen[str], str]:
    """Start the server as a child process; returns it and the URL it prints."""
    env = dict(os.environ, XDG_STATE_HOME=str(tmp / "state"), XDG_CONFIG_HOME=str(tmp / "config"),
               PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "cepb_annotate", "serve", str(photo), "--session", str(session),
         "--subset", "1", "--port", "0", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        match = URL.search(line)
        if match:
            proc.head = "".join(lines)  # type: ignore[attr-defined]  # what it printed on starting
            return proc, match.group(1)
    proc.kill()
    raise AssertionError("serve did not print its URL:\n" + "".join(lines))


def canvas_point(page: Any, dx: float, dy: float) -> tuple[float, float]:
    """A point on the canvas, relative to its centre (the photo fills the middle)."""
    box = page.locator("canvas").first.bounding_box()
    return box["x"] + box["width"] / 2 + dx, box["y"] + box["height"] / 2 + dy


def wait_until(condition: Any, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError("timed out")


def test_edits_survive_a_killed_server(tmp_path: Path, browser: Any) -> None:
    from cepb_annotate.formats.images import encode_png

    photo = tmp_path / "trial.png"
    pixels = np.full((600, 800, 3), 190, np.uint8)
    pixels[::40] = 110
    photo.write_bytes(encode_png(pixels))
    session = tmp_path / "trial.cepb-session.json"

    proc, url = serve(photo, session, tmp_path)
    try:
        ctx = bh.OfflineContext(browser)
        page = bh.open_app(ctx.context, url)
        time.sleep(1.0)
        bh.close_notices(page)
        bh.gui_input(page, "Find object").fill("tomato")
        bh.wait_for_text(page, "Outlining")
        for dx, dy in [(-120, -80), (80, -80), (80, 60), (-120, 60), (-120, -80)]:
            page.mouse.click(*canvas_point(page, dx, dy))
            time.sleep(0.4)
        bh.wait_for_text(page, "Selected")
        wait_until(lambda: session.exists() and "Tomato Soup can" in session.read_text(encoding="utf-8"))
        time.sleep(0.2)
        ctx.close()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)

    proc, url = serve(photo, session, tmp_path)
    try:
        ctx = bh.OfflineContext(browser)
        page = bh.open_app(ctx.context, url)
        bh.wait_for_text(page, "Tomato Soup can")
        row = page.evaluate(
            """() => [...document.querySelectorAll('tr')].map(r => [...r.querySelectorAll('td')]
                   .map(c => c.innerText.trim())).find(c => c.length === 6 && c[1] === 'Tomato Soup can')""")
        assert row[0] == "1" and row[3] == "0 %"  # rank 1, nothing in front of it
        artifacts = Path(__file__).parent / "artifacts"
        artifacts.mkdir(exist_ok=True)
        page.screenshot(path=str(artifacts / "restart_after_kill.png"))
        page.get_by_role("button", name="Undo (Z)").click()  # undoing the close reopens the outline
        bh.wait_for_text(page, "Outlining")
        assert ctx.external == []
        ctx.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    assert proc.returncode == 0


def test_a_server_open_to_the_network_says_so_in_the_page(tmp_path: Path, browser: Any) -> None:
    from cepb_annotate.formats.images import encode_png

    photo = tmp_path / "trial.png"
    photo.write_bytes(encode_png(np.full((60, 80, 3), 190, np.uint8)))
    proc, url = serve(photo, tmp_path / "open.session.json", tmp_path, "--host", "0.0.0.0")
    try:
        ctx = bh.OfflineContext(browser)
        page = bh.open_app(ctx.context, url)
        bh.wait_for_text(page, "Listening on 0.0.0.0: anyone who can reach port")
        assert page.evaluate("() => document.body.innerText").count("can see and edit this session") >= 1
        ctx.close()
    finally:
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=20)
    assert "warning: listening on 0.0.0.0" in proc.head + rest  # type: ignore[attr-defined]
