"""Soak test: what the tool does with thousands of damaged files, and where its limits are.

Not part of CI (a few minutes on a two-core machine). Each section is a subcommand;
``all`` runs every section in turn::

    python benchmarks/soak.py fuzz              # >= 10,000 mutants of every input kind
    python benchmarks/soak.py fuzz --mutants 500 --cli 5    # a quick look
    python benchmarks/soak.py limits            # the largest inputs `check` handles
    python benchmarks/soak.py properties        # the property tests, 20 times deeper
    python benchmarks/soak.py kill              # serve killed 100 times while edits arrive
    python benchmarks/soak.py tabs              # two browser pages, 1,000 interleaved edits
    python benchmarks/soak.py all

**fuzz**: every input kind the tool reads (a scene file, a CVAT COCO JSON and its ZIP, a
CVAT XML and its ZIP, photos given with ``--photo``) is mutated ``--mutants`` times, by
structure (a value replaced by a hostile one, a key deleted or duplicated, elements
dropped) and by bytes (flipped, inserted, cut, truncated), and each mutant goes through
``check --json`` in-process, ``--cli`` of them through the ``cepb-annotate`` command. It
counts the located exit-2 errors, the unlocated ones, tracebacks, hangs (``--timeout``
seconds per file) and, of the mutations that must not change any number (formatting,
key order, unknown keys, re-compression, re-encoding a photo), those whose numbers
differ from the unmutated file's. Mutants that traceback, hang or change a number are
kept in ``--keep`` to be replayed.

**limits**: the largest photo, the most objects, the most vertices, the longest label,
the most unmatched labels and the largest masks that `check` handles, each timed with
its peak memory (each in a fresh process), and the error past each limit.

**properties**: the Hypothesis property tests of the readers, writers and the outline
policy under the ``soak`` profile (random seeds, twenty times the examples of CI's
derandomised ``ci`` profile), so that a counterexample CI's fixed examples miss is found
here first.

**kill**: ``--runs`` (100) times, `serve`'s own start (the session file continued, the
autosaver, the viser server and the app) runs in a child process that makes scripted
edits (add an outline, drag a vertex, re-rank, delete, undo; each acknowledged on stdout
with the time it was applied) until it is killed with SIGKILL at a random moment; the
session file is then read back and compared with a replay of the same edits: sessions
that failed to load, states that no prefix of the edits gives, and edits acknowledged
more than a second before the kill that are missing. The next run restarts on the
same input and session file. ``--unfair-lock`` serves with ``threading.RLock`` (the lock
before :class:`~cepb_annotate.session.fairlock.FairRLock`) to compare.

**tabs**: one server, two headless-Chromium pages (a window each); ``--edits`` (1,000)
edits made through the pages as a user makes them (type an object id, click the
corners; click inside an outline and drag a vertex handle; press PageUp/PageDown,
Delete; press Z), interleaved: each step is one action of a page chosen at random, so
one page draws its outline point by point while the other edits. Each page has its own
chosen object, outline and selection: an outline of an object the other page chose
counts as a failure. At the end both pages' objects tables and shared scene nodes are
compared, each page's own nodes (handles, outline being drawn) with its tab's state,
the pages with the session's objects and the session file read back with the server.

Sections register in :data:`SECTIONS` (a subcommand, a function of the parsed
arguments returning the exit code).

Timings depend on the machine's load: compare them within one run.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import functools
import io
import json
import math
import multiprocessing
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
import traceback
import zipfile
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from PIL import Image as PILImage

from cepb_annotate import cli
from cepb_annotate.formats.resources import sample

SurrogateString = json.loads('"x\\ud800"')
HOSTILE_VALUES: list[Any] = [
    None, True, False, 0, -1, 1, 2, 7, 2**53, 2**53 + 1, 10**30, -(10**30), 1e308, -1e308, 1e-308, 0.5, -0.0,
    "", " ", "x", "Mug", "0", "1e999", "NaN", "x" * 300, SurrogateString, "bell\x07", "\u202e", "\U0001f600",
    [], [[]], [0, 0], [1, 2, 3], {}, {"counts": "0", "size": [1, 1]}, {"counts": [0, 1], "size": [1, 1]},
    [[0, 0, 10, 0, 10, 10, 0, 10]], [[0, 0, 10, 10, 10, 0, 0, 10]], [[0, 0, 1e7, 0, 0, 1e7]],
]
XML_VALUES = ["", "0", "-1", "1", "2", "1e9", "1e400", "nan", "inf", "x", "9" * 30, "&#1;", "&#55296;", "&amp;",
              "0,0;10,0", "0,0;10,0;10,10;0,10", "0,0;1e9,0;0,1e9", "1, 2", "Mug", "x" * 300]
XML_PIECES = ['"', "<", ">", "/", "=", ";", ",", "-", "0", "<!DOCTYPE a>", "<image>", "</image>", 'z_order="x"',
              "<!-- c -->", "&x;", "\x00", "\xff"]


@dataclasses.dataclass(frozen=True)
class Mutant:
    data: bytes
    how: str
    neutral: bool
    """The mutation must not change any number (formatting, key order, unknown keys, ...)."""


@dataclasses.dataclass(frozen=True)
class Kind:
    """One input kind: its unmutated bytes, the file name and the command line that checks it."""

    name: str
    suffix: str
    original: bytes
    mutate: Callable[[bytes, random.Random], Mutant]
    argv: Callable[[str], list[str]]
    """The ``check`` arguments for the mutant at this path."""


# --- mutations ------------------------------------------------------------------------


def _byte_mutation(data: bytes, rng: random.Random) -> Mutant:
    b = bytearray(data)
    op = rng.choice(["flip", "flip", "insert", "cut", "truncate", "duplicate"])
    if op == "flip":
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
    elif op == "insert":
        pos = rng.randrange(len(b) + 1)
        b[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    elif op == "cut":
        pos = rng.randrange(len(b))
        del b[pos : pos + rng.randint(1, 64)]
    elif op == "truncate":
        del b[rng.randrange(len(b)) :]
    else:
        pos, size = rng.randrange(len(b)), rng.randint(1, 256)
        b[pos:pos] = b[pos : pos + size]
    return Mutant(bytes(b), f"bytes:{op}", False)


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, prefix + (i,))


def _parent(doc: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        doc = doc[key]
    return doc


def _json_mutation(data: bytes, rng: random.Random, *, free_keys: tuple[tuple[Any, ...], ...]) -> Mutant:
    """A structural change of a JSON document; ``free_keys`` are the objects where an
    unknown key is kept without changing any number (not the ``cepb`` blocks)."""
    doc = json.loads(data)
    paths = [p for p in _paths(doc) if p]
    op = rng.choice(["set", "set", "set", "delete", "duplicate-key", "swap", "reformat", "reorder", "unknown-key"])
    if op == "reformat":
        indent = rng.choice([None, 0, 1, 4, "\t"])
        text = json.dumps(doc, indent=indent, ensure_ascii=rng.random() < 0.5, separators=rng.choice([None, (",", ":")]))
        prefix = "\ufeff" if rng.random() < 0.2 else ""
        return Mutant((prefix + text).encode("utf-8"), "json:reformat", True)
    if op == "reorder":
        def shuffled(value: Any) -> Any:
            if isinstance(value, dict):
                items = list(value.items())
                rng.shuffle(items)
                return {k: shuffled(v) for k, v in items}
            if isinstance(value, list):
                return [shuffled(v) for v in value]
            return value
        return Mutant(json.dumps(shuffled(doc)).encode(), "json:reorder-keys", True)
    if op == "unknown-key":
        where = rng.choice(free_keys)
        target = doc
        for key in where:
            target = target[key] if not isinstance(target, list) else target[rng.randrange(len(target))]
        if isinstance(target, dict):
            target[f"x_{rng.randrange(10**6)}"] = rng.choice(["", 1, [1, 2], {"a": None}])
        return Mutant(json.dumps(doc).encode(), f"json:unknown-key {'.'.join(map(str, where))}", True)
    path = rng.choice(paths)
    parent = _parent(doc, path)
    if op == "set":
        value = rng.choice(HOSTILE_VALUES) if rng.random() < 0.8 else rng.choice([rng.randint(-5, 5000),
                                                                                   rng.uniform(-10, 5000)])
        parent[path[-1]] = copy.deepcopy(value)
        return Mutant(json.dumps(doc).encode(), f"json:set {path} = {value!r}"[:160], False)
    if op == "delete":
        del parent[path[-1]]
        return Mutant(json.dumps(doc).encode(), f"json:delete {path}", False)
    if op == "swap" and isinstance(parent, list) and len(parent) > 1:
        i, j = rng.sample(range(len(parent)), 2)
        parent[i], parent[j] = parent[j], parent[i]
        return Mutant(json.dumps(doc).encode(), f"json:swap {path[:-1]}[{i}, {j}]", False)
    # duplicate a key: text-level, since a dict cannot hold it twice
    text = json.dumps(doc)
    keys = list(re.finditer(r'"([A-Za-z_]+)": ', text))
    m = rng.choice(keys)
    insert = f'"{m.group(1)}": {json.dumps(rng.choice([[], 0, None, "x"]))}, '
    return Mutant((text[: m.start()] + insert + text[m.start() :]).encode(), f"json:duplicate-key {m.group(1)}", False)


def _xml_mutation(data: bytes, rng: random.Random) -> Mutant:
    text = data.decode("utf-8")
    op = rng.choice(["attribute", "attribute", "attribute", "piece", "drop-element", "copy-element", "whitespace",
                     "comment", "reorder-attributes", "unknown-attribute"])
    attrs = list(re.finditer(r'(\w+)="([^"]*)"', text))
    if op == "attribute":
        m = rng.choice(attrs)
        value = rng.choice(XML_VALUES)
        return Mutant((text[: m.start(2)] + value + text[m.end(2) :]).encode(), f"xml:{m.group(1)}={value!r}"[:120],
                      False)
    if op == "piece":
        pos = rng.randrange(len(text) + 1)
        piece = rng.choice(XML_PIECES)
        return Mutant((text[:pos] + piece + text[pos + rng.randint(0, 3) :]).encode("utf-8", "surrogateescape"),
                      f"xml:piece {piece!r}", False)
    shapes = list(re.finditer(r"<(polygon|box|mask|ellipse|attribute)\b[^>]*?(/>|>.*?</\1>)", text, re.S))
    if op in ("drop-element", "copy-element") and shapes:
        m = rng.choice(shapes)
        replacement = "" if op == "drop-element" else m.group(0) + m.group(0)
        return Mutant((text[: m.start()] + replacement + text[m.end() :]).encode(), f"xml:{op} {m.group(1)}", False)
    if op == "whitespace":
        return Mutant(re.sub(r">\s*<", lambda _: ">" + rng.choice(["", "\n", "\n\t  ", " "]) + "<", text).encode(),
                      "xml:whitespace", True)
    if op == "comment":
        ends = [m.end() for m in re.finditer(r">", text)]
        at = rng.choice(ends)
        return Mutant((text[:at] + "<!-- soak -->" + text[at:]).encode(), "xml:comment", True)
    if op == "reorder-attributes":
        def reorder(m: re.Match[str]) -> str:
            items = re.findall(r'\w+="[^"]*"', m.group(2))
            rng.shuffle(items)
            return f"<{m.group(1)} {' '.join(items)}{m.group(3)}"
        return Mutant(re.sub(r"<(\w+) ([^<>]*?)(/?>)", reorder, text).encode(), "xml:reorder-attributes", True)
    m = rng.choice(list(re.finditer(r"<(polygon|box|mask|image)\b", text)))
    return Mutant((text[: m.end()] + ' soak_unknown="1"' + text[m.end() :]).encode(), "xml:unknown-attribute", True)


def _zip_of(members: dict[str, bytes], compression: int = zipfile.ZIP_DEFLATED, level: int | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression, compresslevel=level) as z:
        for name, content in members.items():
            z.writestr(name, content)
    return buf.getvalue()


def _zip_mutation(members: dict[str, bytes], inner: str, mutate_inner: Callable[[bytes, random.Random], Mutant]
                  ) -> Callable[[bytes, random.Random], Mutant]:
    def mutate(data: bytes, rng: random.Random) -> Mutant:
        r = rng.random()
        if r < 0.35:
            return _byte_mutation(data, rng)
        if r < 0.5:
            compression = rng.choice([zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA])
            return Mutant(_zip_of(members, compression), f"zip:recompress {compression}", True)
        changed = mutate_inner(members[inner], rng) if rng.random() < 0.7 else _byte_mutation(members[inner], rng)
        return Mutant(_zip_of({**members, inner: changed.data}), f"zip:{inner}:{changed.how}", changed.neutral)
    return mutate


def _photo_mutation(data: bytes, rng: random.Random) -> Mutant:
    r = rng.random()
    if r < 0.15:
        with PILImage.open(io.BytesIO(data)) as im:
            buf = io.BytesIO()
            im.convert("RGB").save(buf, format="JPEG", quality=rng.randint(40, 95))
        return Mutant(buf.getvalue(), "photo:re-encode", True)
    if r < 0.25:
        return Mutant(data + bytes(rng.randrange(256) for _ in range(rng.randint(1, 64))), "photo:trailing-bytes", True)
    if r < 0.6:  # the header, where the size and markers are
        b = bytearray(data)
        for _ in range(rng.randint(1, 3)):
            b[rng.randrange(min(len(b), 700))] = rng.randrange(256)
        return Mutant(bytes(b), "photo:header-bytes", False)
    return _byte_mutation(data, rng)


# --- the input kinds ------------------------------------------------------------------------


def kinds(folder: Path) -> list[Kind]:
    """The unmutated inputs: the bundled samples, and a CVAT XML ZIP made from them."""
    scene = sample("subset1_scene.json").read_bytes()
    coco_zip = sample("subset1_cvat_coco.zip").read_bytes()
    with zipfile.ZipFile(io.BytesIO(coco_zip)) as z:
        coco_member = "annotations/instances_default.json"
        coco = z.read(coco_member)
    xml = sample("subset1_cvat.xml").read_bytes()
    photo = sample("subset1_scene.jpg").read_bytes()
    xml_members = {"annotations.xml": xml, "images/default/subset1_scene.jpg": photo}
    scene_path = folder / "subset1_scene.json"
    scene_path.write_bytes(scene)
    coco_free: tuple[tuple[Any, ...], ...] = (("images",), ("annotations",), (), ("info",))
    scene_free: tuple[tuple[Any, ...], ...] = (("images",), ("annotations",), ())
    return [
        Kind("scene file", ".json", scene, _mixed(lambda d, r: _json_mutation(d, r, free_keys=scene_free)),
             lambda p: ["check", p, "--json"]),
        Kind("CVAT COCO JSON", ".json", coco, _mixed(lambda d, r: _json_mutation(d, r, free_keys=coco_free)),
             lambda p: ["check", p, "--json"]),
        Kind("CVAT COCO ZIP", ".zip", coco_zip,
             _zip_mutation({coco_member: coco}, coco_member, lambda d, r: _json_mutation(d, r, free_keys=coco_free)),
             lambda p: ["check", p, "--json"]),
        Kind("CVAT XML", ".xml", xml, _mixed(_xml_mutation), lambda p: ["check", p, "--json"]),
        Kind("CVAT XML ZIP", ".zip", _zip_of(xml_members), _zip_mutation(xml_members, "annotations.xml", _xml_mutation),
             lambda p: ["check", p, "--json"]),
        Kind("photo", ".jpg", photo, _photo_mutation, lambda p: ["check", str(scene_path), "--photo", p, "--json"]),
    ]


def _mixed(structural: Callable[[bytes, random.Random], Mutant]) -> Callable[[bytes, random.Random], Mutant]:
    def mutate(data: bytes, rng: random.Random) -> Mutant:
        return structural(data, rng) if rng.random() < 0.7 else _byte_mutation(data, rng)
    return mutate


# --- running a mutant -----------------------------------------------------------------------


class _Hang(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Hang()


def numbers(report_json: str) -> list[Any]:
    """What must not change under a neutral mutation: per trial, gamma, D, the maximum and
    every object's depth rank and occluded fraction (by uid)."""
    report = json.loads(report_json)
    out = []
    for trial in report["trials"]:
        objects = sorted((str(o.get("uid")), o.get("depth_rank"), o.get("occlusion")) for o in trial["objects"])
        out.append((trial.get("gamma"), trial.get("scene_difficulty"), trial.get("max_score"), objects))
    return out


def check_in_process(argv: list[str], timeout: float) -> tuple[str, str, str, float]:
    """(outcome, stdout, detail, seconds): outcome is ok | located | unlocated | traceback | hang."""
    out, err = io.StringIO(), io.StringIO()
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    start = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(argv)
    except _Hang:
        return "hang", "", f"more than {timeout} s", time.perf_counter() - start
    except BaseException:  # what the fuzzer is looking for: any exception at all
        signal.setitimer(signal.ITIMER_REAL, 0)
        return "traceback", "", traceback.format_exc(limit=-3), time.perf_counter() - start
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    seconds = time.perf_counter() - start
    if code == 0:
        return "ok", out.getvalue(), "", seconds
    message = err.getvalue()
    lines = [line for line in message.splitlines() if not line.startswith("note: ")]
    name = Path(argv[1] if "--photo" not in argv else argv[argv.index("--photo") + 1]).name
    located = code == 2 and len(lines) == 1 and lines[0].startswith("cepb-annotate check: error: ") and (
        name in lines[0] or "--photo" in argv)
    return ("located" if located else "unlocated"), "", message.strip()[-300:], seconds


def check_cli(argv: list[str], timeout: float) -> tuple[str, str, str, float]:
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "cepb_annotate", *argv], capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return "hang", "", f"more than {timeout} s", time.perf_counter() - start
    seconds = time.perf_counter() - start
    if "Traceback (most recent call last)" in done.stderr:
        return "traceback", "", done.stderr[-600:], seconds
    if done.returncode == 0:
        return "ok", done.stdout, "", seconds
    lines = [line for line in done.stderr.splitlines() if not line.startswith("note: ")]
    located = done.returncode == 2 and len(lines) == 1 and lines[0].startswith("cepb-annotate check: error: ")
    return ("located" if located else "unlocated"), "", done.stderr.strip()[-300:], seconds


@dataclasses.dataclass
class Tally:
    kind: str
    counts: Counter[str] = dataclasses.field(default_factory=Counter)
    cli: Counter[str] = dataclasses.field(default_factory=Counter)
    neutral: int = 0
    neutral_refused: int = 0
    changed: int = 0
    slowest: float = 0.0
    examples: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0


def fuzz_kind(args: tuple[int, str, int, int, int, float, float, str]) -> Tally:
    index, folder_name, seed, mutants, cli_count, timeout, cli_timeout, keep = args
    folder = Path(folder_name)
    kind = kinds(folder)[index]
    work = folder / f"kind{index}"
    work.mkdir(exist_ok=True)
    rng = random.Random(seed * 1000 + index)
    tally = Tally(kind.name)
    started = time.perf_counter()
    original_path = work / f"original{kind.suffix}"
    original_path.write_bytes(kind.original)
    outcome, stdout, detail, _ = check_in_process(kind.argv(str(original_path)), 60)
    if outcome != "ok":
        raise SystemExit(f"{kind.name}: the unmutated file does not pass check: {detail}")
    baseline = numbers(stdout)
    cli_every = max(1, mutants // cli_count) if cli_count else 0
    for n in range(mutants):
        mutant = kind.mutate(kind.original, rng)
        path = work / f"mutant{kind.suffix}"
        path.write_bytes(mutant.data)
        argv = kind.argv(str(path))
        outcome, stdout, detail, seconds = check_in_process(argv, timeout)
        tally.counts[outcome] += 1
        tally.slowest = max(tally.slowest, seconds)
        bad = outcome in ("traceback", "hang", "unlocated")
        if mutant.neutral:
            tally.neutral += 1
            if outcome == "ok" and numbers(stdout) != baseline:
                tally.changed += 1
                bad = True
                detail = "numbers differ from the unmutated file's"
            elif outcome != "ok":
                tally.neutral_refused += 1
        if cli_every and n % cli_every == 0:
            cli_outcome, _, cli_detail, _ = check_cli(argv, cli_timeout)
            tally.cli[cli_outcome] += 1
            if cli_outcome in ("traceback", "hang", "unlocated"):
                bad, detail = True, f"(cli) {cli_detail}"
        if bad:
            kept = Path(keep) / f"{kind.name.replace(' ', '_')}-{n}{kind.suffix}"
            kept.parent.mkdir(parents=True, exist_ok=True)
            kept.write_bytes(mutant.data)
            if len(tally.examples) < 5:
                tally.examples.append(f"{outcome} [{mutant.how}] {kept}: {detail.strip().splitlines()[-1] if detail else ''}")
    tally.seconds = time.perf_counter() - started
    return tally


def run_fuzz(ns: argparse.Namespace) -> int:
    print(f"fuzz: {ns.mutants:,} mutants of each input kind through `check --json` in-process, {ns.cli} of them "
          f"also through the CLI; seed {ns.seed}, timeout {ns.timeout} s per file ({ns.workers} worker processes)")
    with tempfile.TemporaryDirectory(prefix="cepb-soak-") as folder:
        names = [k.name for k in kinds(Path(folder))]
        jobs = [(i, folder, ns.seed, ns.mutants, ns.cli, ns.timeout, ns.cli_timeout, ns.keep) for i in range(len(names))]
        started = time.perf_counter()
        with multiprocessing.get_context("fork").Pool(ns.workers) as pool:
            tallies = pool.map(fuzz_kind, jobs, chunksize=1)
        wall = time.perf_counter() - started
    header = (f"{'input kind':<16} {'mutants':>8} {'ok':>6} {'located':>8} {'unlocated':>9} {'traceback':>9} "
              f"{'hang':>5} {'neutral':>8} {'changed':>8} {'slowest':>8} | {'CLI: ok/located/other':>22}")
    print(header)
    print("-" * len(header))
    total: Counter[str] = Counter()
    changed = 0
    for t in tallies:
        c = t.counts
        total.update(c)
        changed += t.changed
        other = sum(v for k, v in t.cli.items() if k not in ("ok", "located"))
        print(f"{t.kind:<16} {sum(c.values()):>8,} {c['ok']:>6,} {c['located']:>8,} {c['unlocated']:>9,} "
              f"{c['traceback']:>9,} {c['hang']:>5,} {t.neutral:>8,} {t.changed:>8,} {t.slowest:>7.2f}s | "
              f"{t.cli['ok']:>6}/{t.cli['located']}/{other}")
    print(f"{'all':<16} {sum(total.values()):>8,} {total['ok']:>6,} {total['located']:>8,} {total['unlocated']:>9,} "
          f"{total['traceback']:>9,} {total['hang']:>5,} {sum(t.neutral for t in tallies):>8,} {changed:>8,}")
    print(f"neutral mutants refused (formatting, key order, unknown keys, re-compression, re-encoding): "
          f"{sum(t.neutral_refused for t in tallies):,}; wall time {wall:.0f} s")
    for t in tallies:
        for line in t.examples:
            print(f"  {t.kind}: {line}")
    failures = total["traceback"] + total["hang"] + total["unlocated"] + changed
    failures += sum(v for t in tallies for k, v in t.cli.items() if k not in ("ok", "located"))
    return 1 if failures else 0


# --- limits ----------------------------------------------------------------------------------


def _square_grid(n: int) -> list[list[float]]:
    cols = max(1, int(math.sqrt(n)))
    out = []
    for k in range(n):
        x, y = (k % cols) * 40.0, (k // cols) * 40.0
        out.append([x, y, x + 60, y, x + 60, y + 60, x, y + 60])  # overlapping neighbours
    return out


def coco_file(polygons: list[list[float]], *, labels: list[str] | None = None, width: int = 4000,
              height: int = 4000, masks: list[dict[str, Any]] | None = None) -> bytes:
    names = labels or ["Mug"]
    categories = [{"id": i + 1, "name": name} for i, name in enumerate(dict.fromkeys(names))]
    cat = {c["name"]: c["id"] for c in categories}
    anns = []
    for k, poly in enumerate(polygons):
        anns.append({"id": k + 1, "image_id": 1, "category_id": cat[names[k % len(names)]], "segmentation": [poly],
                     "area": 0, "bbox": [0, 0, 1, 1], "iscrowd": 0, "attributes": {"depth": k + 1}})
    for mask in masks or []:
        anns.append({"id": len(anns) + 1, "image_id": 1, "category_id": 1, "segmentation": mask, "area": 0,
                     "bbox": [0, 0, 1, 1], "iscrowd": 1, "attributes": {"depth": len(anns) + 1}})
    doc = {"categories": categories, "images": [{"id": 1, "width": width, "height": height, "file_name": "a.jpg"}],
           "annotations": anns}
    return json.dumps(doc).encode()


def _smooth_ring(vertices: int, cx: float = 2000, cy: float = 2000, r: float = 1500) -> list[float]:
    flat = []
    for k in range(vertices):
        t = 2 * math.pi * k / vertices
        rr = r * (1 + 0.05 * math.sin(9 * t))
        flat += [cx + rr * math.cos(t), cy + rr * math.sin(t)]
    return flat


def _star(vertices: int, step: int) -> list[float]:
    flat = []
    for i in range(vertices):
        t = 2 * math.pi * i * step / vertices
        flat += [2000 + 1500 * math.cos(t), 2000 + 1500 * math.sin(t)]
    return flat


def _jpeg(width: int, height: int) -> bytes:
    image = PILImage.new("RGB", (width, height), (180, 170, 160))
    buf = io.BytesIO()
    image.save(buf, format="JPEG", quality=80)
    return buf.getvalue()


def measure(argv: list[str]) -> tuple[int, float, float, str]:
    """(exit code, seconds, peak MiB, last stderr line) of ``cepb-annotate ARGV`` in a fresh process."""
    # VmHWM is the peak of this process's own memory (ru_maxrss would also count the parent's,
    # which Linux carries across the exec).
    code = ("import re, sys, time; from cepb_annotate import cli; t = time.perf_counter(); "
            "c = cli.main(sys.argv[1:]); s = time.perf_counter() - t; "
            "hwm = re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1); "
            "print(f'@@ {c} {s} {hwm}', file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=1800,
                          stdin=subprocess.DEVNULL)
    tail = [line for line in done.stderr.splitlines() if line.startswith("@@ ")]
    if not tail:
        return done.returncode, float("nan"), float("nan"), done.stderr.strip()[-300:]
    _, c, s, rss = tail[-1].split()
    message = [line for line in done.stderr.splitlines() if not line.startswith(("@@ ", "note: "))]
    return int(c), float(s), int(rss) / 1024, (message[-1] if message else "")


def run_limits(ns: argparse.Namespace) -> int:
    from cepb_annotate.core.outlines import MAX_CROSSINGS
    from cepb_annotate.formats.images import MAX_PIXELS
    from cepb_annotate.formats.masks import MAX_MASK_RUNS
    from cepb_annotate.formats.scene_file import MAX_LABEL, MAX_OBJECTS, MAX_VERTICES

    print("limits: `check --json` on generated inputs, each in a fresh process (time from the call, peak memory of "
          "the whole process; an idle `check` of the sample scene is the baseline)")
    rows: list[tuple[str, str, list[str]]] = []
    with tempfile.TemporaryDirectory(prefix="cepb-limits-") as tmp:
        folder = Path(tmp)

        def file(name: str, data: bytes) -> str:
            path = folder / name
            path.write_bytes(data)
            return str(path)

        rows.append(("baseline", "the sample scene (10 objects)", ["check", str(sample("subset1_scene.json")), "--json"]))
        for n in (100, 300, MAX_OBJECTS):
            rows.append(("objects", f"{n:,} overlapping objects", ["check", file(f"objects{n}.json", coco_file(
                _square_grid(n))), "--json"]))
        rows.append(("objects", f"{MAX_OBJECTS + 1:,} objects (past the limit)", ["check", file("objects_past.json",
                     coco_file(_square_grid(MAX_OBJECTS + 1))), "--json"]))
        for v in (10_000, 30_000, MAX_VERTICES):
            rows.append(("vertices", f"one outline of {v:,} vertices", ["check", file(f"verts{v}.json",
                         coco_file([_smooth_ring(v)])), "--json"]))
        rows.append(("vertices", f"{MAX_VERTICES + 1:,} vertices (past the limit)", ["check", file("verts_past.json",
                     coco_file([_smooth_ring(MAX_VERTICES + 1)])), "--json"]))
        rows.append(("crossings", "a star ring crossing itself 779 times, repaired",
                     ["check", file("star_ok.json", coco_file([_star(41, 20)])), "--json"]))
        rows.append(("crossings", f"a ring crossing itself more than {MAX_CROSSINGS:,} times", ["check", file(
            "star_past.json", coco_file([_star(401, 200)])), "--json"]))
        rows.append(("labels", f"a label of {MAX_LABEL} characters", ["check", file("label_ok.json", coco_file(
            _square_grid(1), labels=["x" * MAX_LABEL])), "--json"]))
        rows.append(("labels", "a label of 1,000,000 characters", ["check", file("label_past.json", coco_file(
            _square_grid(1), labels=["x" * 1_000_000])), "--json"]))
        many = [f"lab object {k}" for k in range(MAX_OBJECTS)]
        rows.append(("labels", f"{MAX_OBJECTS:,} distinct labels, none in the catalog (did you mean x {MAX_OBJECTS:,})",
                     ["check", file("labels_many.json", coco_file(_square_grid(MAX_OBJECTS), labels=many)),
                      "--json"]))
        side = 15_000
        start = 5_000 * side + 5_000
        mask = {"counts": [start, 300, side * side - start - 300], "size": [side, side]}
        data = coco_file([], masks=[mask] * 20, width=side, height=side)
        rows.append(("masks", f"a {len(data) / 1024:.1f} KB file declaring twenty {side * side / 1e6:.0f} MP masks",
                     ["check", file("masks.json", data), "--json"]))
        noise = {"counts": [1, 1] * (MAX_MASK_RUNS + 1) + [4000 * 4000 - 2 * (MAX_MASK_RUNS + 1)], "size": [4000, 4000]}
        rows.append(("masks", f"a mask of more than {MAX_MASK_RUNS:,} runs", ["check", file("mask_noise.json", coco_file(
            [], masks=[noise])), "--json"]))
        side_ok = int(math.sqrt(MAX_PIXELS))
        for label, (w, h) in (("12 MP photo (a phone's)", (4000, 3000)), (f"{w_h(side_ok)} photo (the limit)",
                                                                           (side_ok, side_ok))):
            rows.append(("photo", label, ["check", _photo_scene(folder, w, h), "--photo", file(f"p{w}.jpg", _jpeg(w, h)),
                                          "--json"]))
        rows.append(("photo", "a photo of 100,010,000 pixels (past the limit)", ["check", _photo_scene(folder, 10_001,
                     10_000), "--photo", file("past.jpg", _jpeg_header(10_001, 10_000)), "--json"]))
        print(f"{'what':<10} {'input':<66} {'exit':>4} {'time':>8} {'peak MiB':>9}  message")
        for what, label, argv in rows:
            code, seconds, peak, message = measure(argv)
            shown = message if code else ""
            print(f"{what:<10} {label:<66} {code:>4} {seconds:>7.2f}s {peak:>9.0f}  {shown[:150]}")
    return 0


def w_h(side: int) -> str:
    return f"{side:,} x {side:,} ({side * side / 1e6:.0f} MP)"


def _jpeg_header(width: int, height: int) -> bytes:
    """The markers of a JPEG up to its scan: its size can be read, nothing more."""
    import struct

    def segment(marker: int, body: bytes) -> bytes:
        return bytes([0xFF, marker]) + struct.pack(">H", len(body) + 2) + body

    frame = struct.pack(">BHHB", 8, height, width, 3) + b"\x01\x11\x00\x02\x11\x00\x03\x11\x00"
    return b"\xff\xd8" + segment(0xC0, frame) + segment(0xDA, b"\x03\x01\x00\x02\x00\x03\x00\x00\x3f\x00") + b"\xff\xd9"


def _photo_scene(folder: Path, width: int, height: int) -> str:
    path = folder / f"scene_{width}x{height}.json"
    path.write_bytes(coco_file([[10, 10, 500, 10, 500, 500, 10, 500]], width=width, height=height))
    return str(path)


# --- properties --------------------------------------------------------------------------------

PROPERTY_FILES = ("tests/test_geometry.py", "tests/test_io_scene.py", "tests/test_io_mask.py", "tests/test_io_cvat.py",
                  "tests/test_io_coco.py", "tests/test_io_input.py", "tests/test_hostile_inputs.py")


def run_properties(ns: argparse.Namespace) -> int:
    root = Path(__file__).resolve().parents[1]
    argv = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--hypothesis-profile=soak",
            "--hypothesis-show-statistics" if ns.statistics else "-q", *PROPERTY_FILES]
    print("properties: " + " ".join(argv[1:]))
    started = time.perf_counter()
    done = subprocess.run(argv, cwd=root, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    lines = done.stdout.strip().splitlines()
    failures = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
    for line in failures + lines[-1:]:
        print("  " + line)
    print(f"  ({time.perf_counter() - started:.0f} s)")
    return done.returncode


# --- kill -9 --------------------------------------------------------------------------------------

KILL_OBJECTS = (1, 2, 3, 4, 5, 6, 7, 8, 9, 10)
"""Table I ids the scripted edits outline (subset 1)."""


def scripted_edit(session: Any, rng: random.Random, k: int) -> str:
    """Edit ``k`` of a scripted editing session: add an outline, drag a vertex, re-rank,
    delete or undo, chosen by ``rng`` from the session's state (so replaying the same
    seed on the same state gives the same edits). Returns what it did."""
    from cepb_annotate.core.errors import CepbError

    s = session
    if s.draft is not None:  # an undo reopened an outline: cancel it (an edit too)
        s.cancel_draft() if s.draft else s.begin_outline(rng.choice(KILL_OBJECTS))
        return "cancel"
    drawn = [i for i in s.run.instances if i.outline]
    op = rng.choice(("add", "add", "drag", "drag", "drag", "rank", "rank", "delete", "undo", "undo")) if drawn else "add"
    w, h = s.run.image.width, s.run.image.height
    try:
        if op == "add":
            x, y, size = rng.uniform(0, w - 200), rng.uniform(0, h - 200), rng.uniform(40, 190)
            s.begin_outline(rng.choice(KILL_OBJECTS))
            for p in ((x, y), (x + size, y), (x + size, y + size), (x, y + size)):
                s.add_draft_point(*p)
            s.close_draft()
        elif op == "drag":
            inst = rng.choice(drawn)
            ring = inst.outline[0][0]
            index = rng.randrange(len(ring))
            x, y = ring[index]
            for step in range(1, 6):
                s.move_vertex(inst.uid, 0, 0, index, x + 3 * step, y + 2 * step, drag_id=f"drag {k}")
        elif op == "rank":
            s.set_depth(rng.choice(drawn).uid, rng.randint(1, len(drawn)))
        elif op == "delete":
            s.delete_instance(rng.choice(drawn).uid)
        else:
            s.undo()
    except CepbError as e:
        return f"{op} refused: {e}"
    return op


def _serve_args(scene: Path, session: Path) -> argparse.Namespace:
    from cepb_annotate.commands import serve

    parser = argparse.ArgumentParser()
    serve.add_arguments(parser)
    return parser.parse_args([str(scene), "--session", str(session), "--port", "0"])


def run_kill_child(ns: argparse.Namespace) -> int:
    """The served process of the kill section: `serve`'s own start (session file continued,
    autosave, viser server, the app), then scripted edits under the app's lock, each
    acknowledged on stdout with the time it was applied."""
    from threading import RLock

    from cepb_annotate.app.files import DetailsMemory
    from cepb_annotate.app.shell import AnnotateApp, start_server
    from cepb_annotate.commands import serve
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.errors import CepbError
    from cepb_annotate.session.autosave import Autosaver
    from cepb_annotate.session.fairlock import FairRLock

    catalog, details = load_catalog(), DetailsMemory(Path(ns.session).with_suffix(".details.json"))
    try:
        session, _ = serve.open_session(_serve_args(Path(ns.input), Path(ns.session)), catalog, details)
    except CepbError as e:
        print(f"load-failed {e}", flush=True)
        return 3
    lock = RLock() if ns.unfair_lock else FairRLock()  # serve's lock (RLock: the lock before FairRLock)
    saver = Autosaver(session, lock).start()
    server = start_server("127.0.0.1", 0)
    app = AnnotateApp(server, session, catalog=catalog, details=details, lock=lock)
    print(f"loaded {saver.interval}", flush=True)
    rng = random.Random(ns.seed)
    k = 0
    while True:
        with lock:
            scripted_edit(session, rng, k)
            app.refresh()
        print(f"ack {k} {time.time():.6f}", flush=True)
        k += 1
        time.sleep(0.04)


def run_kill(ns: argparse.Namespace) -> int:
    from cepb_annotate.app.files import DetailsMemory
    from cepb_annotate.commands import serve
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.errors import CepbError
    from cepb_annotate.session.session import Session

    runs = ns.runs if ns.runs is not None else (20 if ns.quick else 100)
    print(f"kill: {runs} runs of serve on the sample scene, scripted edits (add, drag, re-rank, delete, undo) at "
          "~20 a second, SIGKILL at a random moment 0.3-4 s after the session loaded, restarted on the same input")
    catalog = load_catalog()
    rng = random.Random(ns.seed)
    tally: Counter[str] = Counter()
    acked_total = 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cepb-kill-") as tmp:
        folder = Path(tmp)
        scene = folder / "subset1_scene.json"
        scene.write_bytes(sample("subset1_scene.json").read_bytes())
        (folder / "subset1_scene.jpg").write_bytes(sample("subset1_scene.jpg").read_bytes())
        path = folder / "kill.session.json"
        env = dict(os.environ, XDG_STATE_HOME=str(folder / "state"), XDG_CONFIG_HOME=str(folder / "config"))
        before: Any = None
        for run in range(runs):
            if before is None:  # what serve opens from the input, without a session file yet
                before, _ = serve.open_session(_serve_args(scene, folder / "unused.session.json"), catalog,
                                               DetailsMemory(folder / "none.json"))
            before.writer = None
            seed = rng.randrange(2**31)
            child = subprocess.Popen(
                [sys.executable, __file__, "_kill-child", str(scene), str(path), "--seed", str(seed),
                 *(["--unfair-lock"] if ns.unfair_lock else [])],
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
            assert child.stdout is not None
            first = ""
            for line in child.stdout:  # viser prints its banner first
                if line.startswith(("loaded", "load-failed")):
                    first = line
                    break
            if not first.startswith("loaded"):
                tally["failed to load (served)"] += 1
                print(f"  run {run}: the served process could not load the session: {first.strip()}")
                child.wait()
                path.unlink(missing_ok=True)
                before = None
                continue
            acks: list[float] = []

            def read(stream: Any = child.stdout, into: list[float] = acks) -> None:
                for line in stream:
                    if line.startswith("ack "):
                        into.append(float(line.split()[2]))

            import threading

            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            time.sleep(rng.uniform(0.3, 4.0))
            killed_at = time.time()
            child.send_signal(signal.SIGKILL)
            child.wait()
            reader.join(timeout=10)
            acked_total += len(acks)
            must_have = sum(1 for t in acks if t < killed_at - 1.0)
            try:
                restored = Session.restore(path, catalog=catalog)
            except CepbError as e:
                tally["failed to load (after the kill)"] += 1
                print(f"  run {run}: {e}")
                path.unlink(missing_ok=True)
                before = None
                continue
            replay = before
            states = [replay.scene_file]
            edit_rng = random.Random(seed)
            for k in range(len(acks) + 2):  # an edit may be applied (and saved) before its line is read
                scripted_edit(replay, edit_rng, k)
                states.append(replay.scene_file)
            found = [j for j, state in enumerate(states) if state == restored.scene_file]
            if not found:
                tally["restored a state no prefix of the edits gives"] += 1
                print(f"  run {run}: the restored scene matches no prefix of the {len(acks)} acknowledged edits")
            else:
                j = max(found)
                if j < must_have:
                    tally["edits acknowledged > 1 s before the kill, lost"] += must_have - j
                    print(f"  run {run}: restored after edit {j}, but {must_have} were acknowledged > 1 s before "
                          "the kill")
                tally["edits acknowledged, not yet saved (< 1 s)"] += max(0, len(acks) - j)
            before = restored
            tally["runs"] += 1
    print(f"  runs: {tally['runs']} of {runs}; edits acknowledged: {acked_total:,}")
    for key in ("failed to load (served)", "failed to load (after the kill)",
                "edits acknowledged > 1 s before the kill, lost", "restored a state no prefix of the edits gives",
                "edits acknowledged, not yet saved (< 1 s)"):
        print(f"  {key}: {tally[key]:,}")
    print(f"  ({time.perf_counter() - started:.0f} s)")
    bad = tally["failed to load (served)"] + tally["failed to load (after the kill)"] + \
        tally["edits acknowledged > 1 s before the kill, lost"] + tally["restored a state no prefix of the edits gives"]
    return 1 if bad else 0


# --- two tabs ---------------------------------------------------------------------------------------


BESIDE = ((0, 0), (12, 12), (-12, 12), (12, -12), (-12, -12), (24, 0), (0, 24))
"""Photo pixel offsets a click moves to when something of the page covers the spot."""
CLOSE_BESIDE = ((0, 0), (2, 2), (-2, 2), (2, -2), (-2, -2))
"""The same for the click that closes an outline (near its first point)."""


def run_tabs(ns: argparse.Namespace) -> int:
    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import browser_harness as bh
    from playwright.sync_api import Error as PageError
    from playwright.sync_api import TimeoutError as PageTimeout

    from cepb_annotate.app.files import DetailsMemory
    from cepb_annotate.app.shell import AnnotateApp, start_server
    from cepb_annotate.core.catalog import load_catalog
    from cepb_annotate.core.model import Image, Run, SceneFile
    from cepb_annotate.formats.images import encode_jpeg
    from cepb_annotate.session.autosave import Autosaver
    from cepb_annotate.session.fairlock import FairRLock
    from cepb_annotate.session.session import Session
    from cepb_annotate.view import scene as scene_view

    edits = ns.edits if ns.edits is not None else (200 if ns.quick else 1000)
    print(f"tabs: two browser pages (headless Chromium, a window each) on one server, {edits:,} edits made through "
          "the pages (add an outline, drag a vertex, re-rank, delete, undo), interleaved: each step is one action "
          "(a click of an outline's point, a drag, a key) of a page chosen at random, so one page's outline is "
          "drawn while the other edits")
    w, h = 1600, 1200
    pixels = np.full((h, w, 3), 185, np.uint8)
    pixels[::50, :] = 120
    pixels[:, ::50] = 120
    catalog = load_catalog()
    rng = random.Random(ns.seed)
    tally: Counter[str] = Counter()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cepb-tabs-") as tmp:
        path = Path(tmp) / "tabs.session.json"
        session = Session(SceneFile(runs=(Run(Image(1, "trial.jpg", w, h), subset=1),)), catalog=catalog,
                          photos={1: encode_jpeg(pixels)}, path=path)
        lock = FairRLock()  # serve's lock
        saver = Autosaver(session, lock).start()
        server = start_server("127.0.0.1", 0)
        app = AnnotateApp(server, session, catalog=catalog, lock=lock, details=DetailsMemory(Path(tmp) / "d.json"))
        url = f"http://127.0.0.1:{server.get_port()}/"
        with bh.chromium() as browser:
            contexts = [bh.OfflineContext(browser) for _ in range(2)]  # a window each: both render
            pages, clients = [], []
            for ctx in contexts:
                before = set(server.get_clients())
                pages.append(bh.open_app(ctx.context, url))
                while not set(server.get_clients()) - before:
                    time.sleep(0.1)
                clients.append(max(set(server.get_clients()) - before))
            time.sleep(1.0)
            for page in pages:
                bh.close_notices(page)
                page.get_by_role("tab", name="Annotate").click()
            with lock:
                tabs = [app.tabs[c] for c in clients]
            cameras = [bh.settled_camera(server, c) for c in clients]
            boxes = [page.locator("canvas").first.bounding_box() for page in pages]

            def screen(n: int, x: float, y: float) -> tuple[float, float]:
                return bh.pixel_to_screen(cameras[n], app.drawer.frame.to_world([(x, y)])[0], boxes[n])

            def changed(version: int, timeout: float = 8.0) -> bool:
                deadline = time.monotonic() + timeout
                while time.monotonic() < deadline:
                    if session.version != version:  # a read: the lock is not needed to see a change
                        return True
                    time.sleep(0.01)
                return False

            def act(fn: Callable[[], object], what: str) -> bool:
                version = session.version
                t0 = time.perf_counter()
                fn()
                t1 = time.perf_counter()
                seen = changed(version)
                if getattr(ns, "verbose", False):
                    print(f"    [{t0 - started:.1f}] {what}: {t1 - t0:.2f} s to do, {time.perf_counter() - t1:.2f} s until the server "
                          f"changed{'' if seen else ' (no change seen)'}", flush=True)
                if seen:
                    return True
                tally[f"{what}: no change seen"] += 1
                return False

            def click(n: int, x: float, y: float, what: str) -> bool:
                return act(functools.partial(pages[n].mouse.click, *screen(n, x, y)), what)

            def press(n: int, key: str, what: str) -> bool:
                return act(functools.partial(pages[n].keyboard.press, key), what)

            def painted(n: int) -> None:
                """The page has drawn what the server sent it (two frames after the messages)."""
                pages[n].evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

            def first_free(n: int, groups: Sequence[Sequence[tuple[float, float]]]) -> list[int]:
                """For each group of photo pixels, the index of the first one nothing of the page
                (a notification, a panel) covers, or -1 (one look at the page for them all)."""
                return list(pages[n].evaluate(
                    """groups => groups.map(g => g.findIndex(([x, y]) => {
                        const e = document.elementFromPoint(x, y); return e !== null && e.tagName === 'CANVAS'; }))""",
                    [[list(screen(n, x, y)) for x, y in g] for g in groups]))

            def grab_spot(n: int, ring: Sequence[tuple[float, float]], timeout_ms: float = 20_000
                          ) -> tuple[float, float] | None:
                """A vertex of ``ring`` the page shows this tab's handle at (its own ``/handles``
                node, as last sent) and nothing covers: waited for in the page, each frame."""
                world = app.drawer.frame.to_world(list(ring))
                try:
                    index = pages[n].wait_for_function(
                        """vs => { const t = window.__viserSceneTree.getState()['/handles'];
                            if (!t || !t.message.owner) return false;
                            const p = t.message.props.batched_positions;
                            for (let k = 0; k < vs.length; k++) {
                                const [wx, wy, x, y] = vs[k];
                                let shown = false;
                                for (let i = 0; i + 2 < p.length; i += 3)
                                    if (Math.abs(p[i] - wx) < 1e-4 && Math.abs(p[i + 1] - wy) < 1e-4) shown = true;
                                const e = document.elementFromPoint(x, y);
                                if (shown && e !== null && e.tagName === 'CANVAS') return k + 1;
                            }
                            return false; }""",
                        arg=[[float(wp[0]), float(wp[1]), *screen(n, *v)] for wp, v in zip(world, ring)],
                        timeout=timeout_ms).json_value()
                except PageTimeout:
                    return None
                return ring[int(index) - 1]

            def drag(n: int, start: tuple[float, float], end: tuple[float, float]) -> None:
                mouse = pages[n].mouse
                mouse.move(*start)
                mouse.down()
                mouse.move(*end, steps=2)
                mouse.up()

            def select(n: int, uid: str, ring: tuple[tuple[float, float], ...]) -> str | None:
                """Click inside an outline; returns what the tab then has selected."""
                if tabs[n].cursor.selected != uid:
                    # A quarter of the way from a corner to the middle: inside the outline, away from
                    # its label (which sits in the middle of what shows) and from its points; another
                    # corner's, or closer to it, where something covers that spot.
                    cx, cy = (sum(p[i] for p in ring) / len(ring) for i in (0, 1))
                    spots = [(vx + t * (cx - vx), vy + t * (cy - vy)) for t in (0.25, 0.15, 0.4) for vx, vy in ring]
                    k = first_free(n, [spots])[0]
                    if k < 0:
                        tally["select: every spot covered"] += 1
                        return None
                    click(n, *spots[k], "select")
                return tabs[n].cursor.selected

            adding: list[list[tuple[float, float]] | None] = [None, None]
            """Per page: the points of the outline it is drawing still to click (None: none)."""
            chosen: list[int] = [0, 0]
            done = 0
            step = 0
            budget = started + 60 * ns.minutes if getattr(ns, "minutes", None) else math.inf
            hundreds = 0
            while done < edits:
                if done // 100 > hundreds:  # after an add as after any other edit
                    hundreds = done // 100
                    print(f"  {done:,} edits, {step:,} steps ({time.perf_counter() - started:.0f} s)", flush=True)
                if time.perf_counter() > budget:
                    print(f"  stopped after {ns.minutes:g} minutes (--minutes), at {done:,} edits", flush=True)
                    break
                step += 1
                n = rng.randrange(2)
                cur = tabs[n].cursor
                try:
                    if adding[n] is not None:
                        todo = adding[n]
                        assert todo is not None
                        if cur.draft is None:  # another page's undo or a closed outline: start again
                            adding[n] = None
                            tally["outlines given up"] += 1
                            continue
                        x, y = todo.pop(0)
                        before = {i.uid for i in session.run.instances}
                        click(n, x, y, "add point")
                        if not todo:
                            adding[n] = None
                            with lock:
                                new = [i for i in session.run.instances if i.uid not in before]
                            if new:
                                done += 1
                                tally["add"] += 1
                                if new[0].catalog_id != chosen[n]:
                                    tally["outlines of an object another page chose"] += 1
                            else:
                                tally["outlines not closed"] += 1
                        continue
                    if cur.draft is not None:  # a draft this page did not start (an undo reopened one)
                        press(n, "Escape", "cancel")
                        tally["cancel"] += 1
                        continue
                    with lock:
                        drawn = [(i.uid, i.depth, i.outline[0][0]) for i in session.run.instances if i.outline]
                    op = rng.choice(("add", "add", "drag", "drag", "rank", "delete", "undo")) if len(drawn) > 2 else "add"
                    if op == "add":
                        x, y, size = rng.uniform(50, w - 350), rng.uniform(50, h - 350), rng.uniform(120, 300)
                        chosen[n] = rng.randint(1, 10)
                        box = bh.gui_input(pages[n], "Find object")
                        t0 = time.perf_counter()
                        box.fill(str(chosen[n]), force=True)
                        box.blur()  # the keys of later edits go to the photo, not this box
                        if getattr(ns, "verbose", False):
                            print(f"    [{t0 - started:.1f}] find object: {time.perf_counter() - t0:.2f} s", flush=True)
                        deadline = time.monotonic() + 20
                        while (cur.draft != () or cur.draft_object != chosen[n]) and time.monotonic() < deadline:
                            time.sleep(0.01)
                        if cur.draft != () or cur.draft_object != chosen[n]:
                            tally["add: no outline started"] += 1
                            continue
                        # Where a notification covers a corner, a user clicks a little beside it; the
                        # closing click goes within the closing distance of the first point.
                        corners = [(x, y), (x + size, y), (x + size, y + size), (x, y + size)]
                        near = [[(cx + dx, cy + dy) for dx, dy in BESIDE] for cx, cy in corners]
                        picked = first_free(n, near)
                        if min(picked) < 0:
                            tally["add: a corner and every spot beside it covered"] += 1
                            press(n, "Escape", "cancel")
                            continue
                        spots = [g[k] for g, k in zip(near, picked)]
                        fx, fy = spots[0]
                        closing = [(fx + dx, fy + dy) for dx, dy in CLOSE_BESIDE]
                        k = first_free(n, [closing])[0]
                        adding[n] = [*spots, closing[max(k, 0)]]
                        continue
                    uid, depth, ring = rng.choice(drawn)
                    if op == "undo":
                        ok = press(n, "z", "undo")
                    elif op == "drag":
                        uid = select(n, uid, ring) or ""
                        ring = next((r for u, _, r in drawn if u == uid), ())
                        if not ring:
                            tally["drag: nothing selected"] += 1
                            continue
                        # A vertex nothing covers, once the page shows the tab's handle there.
                        vertex = grab_spot(n, rng.sample(list(ring), len(ring)))
                        if vertex is None:
                            tally["drag: no vertex shown with a handle, uncovered"] += 1
                            continue
                        vx, vy = vertex
                        painted(n)
                        target = (vx + rng.uniform(-40, 40), vy + rng.uniform(-40, 40))
                        ok = act(functools.partial(drag, n, screen(n, vx, vy), screen(n, *target)), "drag")
                    elif op == "rank":
                        uid = select(n, uid, ring) or ""
                        depth = next((d for u, d, _ in drawn if u == uid), 1)
                        ok = bool(uid) and press(n, "PageUp" if depth > 1 else "PageDown", "rank")
                    else:
                        ok = bool(select(n, uid, ring)) and press(n, "Delete", "delete")
                    if ok:
                        done += 1
                        tally[op] += 1
                except PageError as e:  # the page did not let the user do it in time: counted, not fatal
                    tally["page actions that failed"] += 1
                    print(f"  step {step}: {str(e).splitlines()[0]}", flush=True)
                    continue
                if getattr(ns, "verbose", False):
                    print(f"  {done}: page {'AB'[n]} {op} ({time.perf_counter() - started:.1f} s)", flush=True)
            # An outline still being drawn is not part of the comparison: cancel it as a user
            # would (Escape), and see the tab's draft gone.
            for n in range(2):
                if tabs[n].cursor.draft is not None:
                    press(n, "Escape", "cancel at the end")
                    tally["outlines cancelled at the end"] += 1
            saver.flush()

            def shown(page: Any) -> Any:
                """The objects table, and the scene nodes the page holds by scope: the shared
                ones (broadcast; with their kind, whether they show, whether they are only a
                parent viser made for them) and the tab's own (its client's)."""
                return page.evaluate(
                    """() => {
                        const shared = [], own = [];
                        for (const [name, node] of Object.entries(window.__viserSceneTree.getState())) {
                            const variants = [[node.message, node.visibility],
                                              [node.shadowed && node.shadowed.message,
                                               node.shadowed && node.shadowed.visibility]];
                            for (const [m, visible] of variants) {
                                if (!m || name === '') continue;
                                if (m.owner) own.push([name, !!m.virtual]);
                                else shared.push([name, m.type, visible !== false, !!m.virtual]);
                            }
                        }
                        shared.sort(); own.sort();
                        return {rows: [...document.querySelectorAll('tr[data-uid]')].map(r => [r.dataset.uid,
                                    r.innerText.replace(/\\s+/g, ' ').trim()]), shared, own,
                                // Names viser's nodeRefFromName keeps after their object went (an
                                // unmounted node leaves its name with null): not what the page shows.
                                stale: Object.entries(window.__viserMutable.nodeRefFromName)
                                    .filter(([k, v]) => v == null).map(([k, v]) => k).sort()};
                    }""")

            # The pages have caught up when what they show stops changing (a loaded page
            # applies the last updates seconds late): read until two reads a second apart agree.
            settle = time.monotonic()
            last = None
            while time.monotonic() - settle < 120:
                time.sleep(1.0)
                for n in range(2):
                    painted(n)
                now = (shown(pages[0]), shown(pages[1]))
                if now == last:
                    break
                last = now
            print(f"  the pages settled {time.monotonic() - settle:.0f} s after the last edit", flush=True)
            a, b = now
            with lock:
                # What the server holds: the shared nodes, and each tab's own (the names).
                server_shared = sorted(server.scene._handle_from_node_name)
                server_own = [sorted(tab.drawer.scene._handle_from_node_name) for tab in tabs]
                # What each tab's state says it shows of its own, by TabDrawer's rule: its
                # selected outline, its handles, the selected object's label where the shared
                # layout leaves it out, the outline it is drawing.
                expected_own = []
                for tab in tabs:
                    with session.viewing(tab.cursor) as s:
                        names = set()
                        uid = s.selected if s.has_trial else None
                        inst = s.selected_instance if uid is not None else None
                        if inst is not None and inst.outline:
                            names.add("/tab/selected")
                        handles = scene_view.vertex_handles_of(s.run, uid) if uid is not None else None
                        if handles is not None and handles.points:
                            names.add("/handles")
                        label = app.drawer.label_of(uid) if uid is not None else None
                        if label is not None and not label[2]:
                            names.add(f"/labels/{uid}")
                        if s.has_trial and s.draft:
                            draft = scene_view.draft_drawing(s.draft)
                            names.add("/draft/points")
                            if len(draft.segments):
                                names.add("/draft/line")
                            if draft.closing is not None:
                                names.add("/draft/closing")
                        expected_own.append(sorted(names))
            for ctx in contexts:
                ctx.close()
        app.close()
        server.stop()
        saver.stop()
        restored = Session.restore(path, catalog=catalog)
        with lock:
            live = session.scene_file
            uids = [i.uid for i in session.run.instances]
    took = time.perf_counter() - started
    print("  edits: " + ", ".join(f"{tally[op]} {op}" for op in ("add", "drag", "rank", "delete", "undo")) +
          f"; also {tally['cancel']} cancelled outlines an undo reopened, {tally['outlines given up']} outlines "
          f"given up (another page's undo took their points), {tally['outlines cancelled at the end']} outlines "
          f"still being drawn at the end, cancelled; {step:,} steps in all")
    misses = {k: v for k, v in tally.items()
              if k.endswith(("no change seen", "nothing selected", "no outline started", "covered"))
              or k == "outlines not closed"}
    missed = ", ".join(f"{key} {v}" for key, v in sorted(misses.items())) or "none"
    print(f"  actions that changed nothing: {sum(misses.values())} ({missed}); page actions that failed (a timeout): "
          f"{tally['page actions that failed']}")
    wrong = tally["outlines of an object another page chose"]
    print(f"  outlines of an object another page had chosen: {wrong}")

    same_rows = a["rows"] == b["rows"]
    same_nodes = a["shared"] == b["shared"]
    shared_is_server = [sorted(x[0] for x in page["shared"]) == server_shared for page in (a, b)]
    own_is_server = [sorted(x[0] for x in page["own"]) == names for page, names in zip((a, b), server_own)]
    own_real = [sorted(x[0] for x in page["own"] if not x[1]) for page in (a, b)]
    own_is_state = [names == want for names, want in zip(own_real, expected_own)]
    own_nodes = all(own_is_server) and all(own_is_state)
    file_same = restored.scene_file == live
    rows_match_session = sorted(r[0] for r in a["rows"]) == sorted(uids)
    shown_a = sum(1 for x in a["shared"] if x[2] and not x[3])
    print(f"  objects at the end: {len(uids)}; both pages' objects tables identical: {same_rows}; both pages' "
          f"shared scene nodes identical (name, kind, shown): {same_nodes} ({len(a['shared'])} nodes, "
          f"{shown_a} shown); each page's shared nodes are the server's: {all(shared_is_server)}")
    print(f"  each page's own nodes (its tab's selected outline, handles, label, outline being drawn): "
          f"A {own_real[0]}, B {own_real[1]}; the same as its tab's on the server: {all(own_is_server)}; as its "
          f"tab's state says: {all(own_is_state)}")
    print(f"  (names viser's nodeRefFromName keeps with no object, set aside: A {a['stale']}, B {b['stale']})")
    if not same_nodes:
        sa, sb = ({tuple(x) for x in page["shared"]} for page in (a, b))
        print(f"  shared scene nodes only on page A: {sorted(sa - sb)}; only on page B: {sorted(sb - sa)}")
    for n, page in enumerate((a, b)):
        if not shared_is_server[n]:
            names = {x[0] for x in page["shared"]}
            print(f"  page {'AB'[n]}'s shared nodes not on the server: {sorted(names - set(server_shared))}; "
                  f"on the server, not on the page: {sorted(set(server_shared) - names)}")
        if not own_is_server[n] or not own_is_state[n]:
            print(f"  page {'AB'[n]}'s own nodes: {page['own']} ([name, only a parent]); its tab's on the server: "
                  f"{server_own[n]}; its tab's state says: {expected_own[n]}")
    print(f"  the pages' rows are the session's objects: {rows_match_session}; the session file equals the "
          f"server's state: {file_same}")
    print(f"  ({took:.0f} s, {took / max(done, 1):.2f} s per edit)")
    ok = same_rows and same_nodes and own_nodes and file_same and rows_match_session and not wrong
    return 0 if ok else 1


# --- the command line ---------------------------------------------------------------------------


SECTIONS: dict[str, tuple[str, Callable[[argparse.Namespace], int]]] = {
    "fuzz": ("mutants of every input kind through check --json", run_fuzz),
    "limits": ("the largest inputs check handles, and the errors past them", run_limits),
    "properties": ("the property tests under the deeper soak profile", run_properties),
    "tabs": ("two browser pages on one server, edits interleaved: both pages and the session file agree", run_tabs),
    "kill": ("serve killed with SIGKILL at random moments while edits arrive, restarted on the same input", run_kill),
}
"""Section name -> (help, runner)."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="section", required=True)
    for name, (text, _) in [*SECTIONS.items(), ("all", ("every section in turn", run_fuzz))]:
        p = sub.add_parser(name, help=text)
        if name in ("fuzz", "all"):
            p.add_argument("--mutants", type=int, default=10_000, help="mutants per input kind (default 10,000)")
            p.add_argument("--cli", type=int, default=20, help="of them, how many also through the CLI (default 20)")
            p.add_argument("--seed", type=int, default=1)
            p.add_argument("--timeout", type=float, default=10.0, help="seconds per file before it counts as a hang")
            p.add_argument("--cli-timeout", type=float, default=120.0)
            p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
            p.add_argument("--keep", default=str(Path(tempfile.gettempdir()) / "cepb-soak-failures"),
                           help="folder for the mutants that failed")
        if name in ("properties", "all"):
            p.add_argument("--statistics", action="store_true", help="print Hypothesis' statistics per test")
        if name in ("kill", "all"):
            p.add_argument("--runs", type=int, help="served processes killed (default 100; 20 with --quick)")
            p.add_argument("--quick", action="store_true", help="fewer runs, for a quick look")
            p.add_argument("--unfair-lock", action="store_true",
                           help="serve with threading.RLock instead of FairRLock (to compare)")
            if name == "kill":
                p.add_argument("--seed", type=int, default=1)
        if name in ("tabs", "all"):
            p.add_argument("--edits", type=int, help="edits through the pages (default 1,000; 200 with --quick)")
            if name == "tabs":
                p.add_argument("--quick", action="store_true", help="fewer edits, for a quick look")
                p.add_argument("--seed", type=int, default=1)
                p.add_argument("--verbose", action="store_true", help="print every edit")
                p.add_argument("--minutes", type=float, help="stop making edits after this long, then compare")
    child = sub.add_parser("_kill-child", help=argparse.SUPPRESS)
    child.add_argument("input")
    child.add_argument("session")
    child.add_argument("--seed", type=int, default=1)
    child.add_argument("--unfair-lock", action="store_true")
    ns = parser.parse_args(argv)
    if ns.section == "_kill-child":
        return run_kill_child(ns)
    if ns.section == "all":
        return max(runner(ns) for runner in (run for _, run in SECTIONS.values()))
    return SECTIONS[ns.section][1](ns)


if __name__ == "__main__":
    raise SystemExit(main())
