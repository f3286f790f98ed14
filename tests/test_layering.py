"""The layers of the package, as a table: what each subpackage may import.

Every module of ``cepb_annotate`` belongs to one row; a new module outside the table, or
an import the table does not allow, fails here. Arrows point down only:

    cli, commands  ->  app  ->  view  ->  session  ->  formats  ->  core
                   app  ->  submission  ->  formats  ->  core
                   synth  ->  formats  ->  core
    commands, app  ->  assist  ->  core
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "cepb_annotate"

# subpackage -> (the package's subpackages it may import, the third-party libraries it may import)
LAYERS: dict[str, tuple[set[str], set[str]]] = {
    "core": (set(), {"numpy", "shapely", "yaml"}),
    "formats": ({"core"}, {"numpy", "shapely", "pycocotools", "cv2", "PIL", "jsonschema", "yaml"}),
    # numba: the z-buffer's kernels (synth/zbuffer.py), compiled once and cached
    "synth": ({"core", "formats"}, {"numpy", "shapely", "cv2", "PIL", "numba"}),
    # pure like the core (arrays in, outlines out, no I/O), but it needs OpenCV (GrabCut,
    # template matching, contours), which the core never loads
    "assist": ({"core"}, {"numpy", "shapely", "cv2"}),
    "submission": ({"core", "formats"}, {"numpy", "shapely", "PIL", "yaml"}),
    "session": ({"core", "formats"}, {"numpy", "shapely"}),
    "view": ({"core", "session"}, {"numpy", "shapely"}),
    # synth: the object chooser's pictures use the synthetic scenes' looks (colours)
    "app": ({"core", "formats", "submission", "session", "view", "assist", "synth"},
            {"numpy", "shapely", "cv2", "PIL", "viser"}),
    "commands": (
        {"core", "formats", "synth", "submission", "session", "view", "app", "assist"},
        {"numpy", "shapely"},
    ),
    # the top-level modules: the package's version, ``python -m`` and the command line
    "": ({"commands", "core"}, set()),
}
# imported by the core, transitively, these would break its purity
NEVER_IN_CORE = ["viser", "cv2", "pycocotools", "PIL", "jsonschema"]


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        out.append((".".join(("cepb_annotate", *rel.parts)), path))
    return out


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "cepb_annotate":
                found += [(node.lineno, f"cepb_annotate.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom) and node.level:
            found.append((node.lineno, "<relative import>"))
    return found


@pytest.mark.parametrize("module,path", _modules(), ids=[m for m, _ in _modules()])
def test_every_module_imports_only_what_its_layer_allows(module: str, path: Path) -> None:
    layer = _layer(module)
    assert layer in LAYERS, f"{module} is in no layer of the table; add its subpackage to LAYERS"
    inner, outer = LAYERS[layer]
    bad = []
    for line, name in _imports(path):
        top = name.split(".")[0]
        if name == "<relative import>":
            bad.append(f"line {line}: a relative import (the package uses absolute imports)")
        elif top == "cepb_annotate":
            parts = name.split(".")
            target = parts[1] if len(parts) > 1 else ""
            if target == "__version__" or target == layer or (layer == "" and target in {"cli"}):
                continue
            if target not in inner:
                bad.append(f"line {line}: {name} ({target or 'the package'} is not below {layer or 'the top level'})")
        elif top not in sys.stdlib_module_names and top != "__future__" and top not in outer:
            bad.append(f"line {line}: {name} (a library {layer or 'the top level'} may not use)")
    assert not bad, f"{module}:\n  " + "\n  ".join(bad)


def test_the_table_names_only_subpackages_that_exist() -> None:
    present = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()} | {""}
    assert set(LAYERS) <= present
    assert present <= set(LAYERS), f"subpackages without a row: {sorted(present - set(LAYERS))}"


def test_every_subpackage_says_what_it_is_and_may_import() -> None:
    for name in LAYERS:
        if not name:
            continue
        doc = ast.get_docstring(ast.parse((PACKAGE / name / "__init__.py").read_text(encoding="utf-8")))
        assert doc and "May import" in doc, f"cepb_annotate/{name}/__init__.py must say what it may import"


def test_the_core_loads_no_gui_or_image_library_even_indirectly() -> None:
    core = [m for m, _ in _modules() if _layer(m) == "core"]
    code = (
        "import importlib, json, sys\n"
        f"for m in {core!r}: importlib.import_module(m)\n"
        f"print(json.dumps([m for m in {NEVER_IN_CORE!r} if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_the_view_loads_no_viser() -> None:
    view = [m for m, _ in _modules() if _layer(m) == "view"]
    code = (
        "import importlib, sys\n"
        f"for m in {view!r}: importlib.import_module(m)\n"
        "print('viser' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
