"""The core stays pure: importing it loads neither the GUI nor the image libraries."""

from __future__ import annotations

import json
import subprocess
import sys

CORE = [
    "cepb_annotate.model",
    "cepb_annotate.errors",
    "cepb_annotate.catalog",
    "cepb_annotate.catalog_yaml",
    "cepb_annotate.outlines",
    "cepb_annotate.geometry",
    "cepb_annotate.sweep",
    "cepb_annotate.scoring",
    "cepb_annotate.checks",
    "cepb_annotate.editing",
    "cepb_annotate.synth",
    "cepb_annotate.synth_shapes",
    "cepb_annotate.study",
]
FORBIDDEN = ["viser", "cv2", "pycocotools", "PIL"]


def test_core_imports_no_gui_or_image_library():
    code = (
        "import importlib, json, sys\n"
        f"for m in {CORE!r}: importlib.import_module(m)\n"
        f"print(json.dumps([m for m in {FORBIDDEN!r} if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_core_modules_one_by_one_import_no_adapter():
    """Each core module alone pulls in no adapter, state or shell module of the package."""
    adapters = ["io_", "export", "overlay", "synth_render", "study_plot", "session", "view", "app", "cli", "commands"]
    code = (
        "import importlib, json, sys\n"
        f"bad = {{}}\n"
        f"for m in {CORE!r}:\n"
        "    before = set(sys.modules)\n"
        "    importlib.import_module(m)\n"
        "    loaded = [n for n in sys.modules if n.startswith('cepb_annotate.')]\n"
        f"    hit = [n for n in loaded if n.split('.')[1].startswith(tuple({adapters!r}))]\n"
        "    if hit: bad[m] = hit\n"
        "print(json.dumps(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == {}
