"""The core stays pure: importing it loads neither the GUI nor the image libraries."""

from __future__ import annotations

import json
import subprocess
import sys

CORE = [
    "cepb_annotate.model",
    "cepb_annotate.geometry",
    "cepb_annotate.outlines",
    "cepb_annotate.sweep",
    "cepb_annotate.catalog",
    "cepb_annotate.scoring",
    "cepb_annotate.checks",
]
FORBIDDEN = ["viser", "cv2", "pycocotools"]


def test_core_imports_no_gui_or_image_library():
    code = (
        "import importlib, json, sys\n"
        f"for m in {CORE!r}: importlib.import_module(m)\n"
        f"print(json.dumps([m for m in {FORBIDDEN!r} if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
