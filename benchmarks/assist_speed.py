"""The assist's proposal time, this checkout against an earlier revision, measured in one run.

    python benchmarks/assist_speed.py [--old main] [--conditions no-depth,floor,depth]
        [--subsets 1,2,3,4] [--first 2] [--scenes 2] [--seed 9000]

The machine is shared and its load changes from minute to minute, so two runs timed
apart cannot be compared. Here the earlier revision's ``cepb_annotate/assist`` (``--old``,
any git revision; ``git archive`` into a temporary folder, its imports of the assist
pointed at that copy; the rest of the package is this checkout's) and this checkout's
run in one process, in turn on the same proposals: the simulated user of
``benchmarks/assist.py`` (one click per object, front to back, every accepted proposal
in front; without depth the scale from the proposals accepted before) outlines each
scene with this checkout's assist, and each of its proposals is then made once by each,
the order alternating from one proposal to the next.

It prints per condition the number of proposals, each revision's time p50 / p95 and the
ratios old / new (of the p50s, the p95s and the median of the per-proposal ratios; and
of the CPU time the process spent on them, every thread counted: the work done, which
the worker thread does not lower), the load average before and after, and whether every proposal is the same: outline, visible
region, pose, agreement, confidence, warnings and every candidate's outline, compared
exactly (coordinates as floats). A proposal that differs is printed with the IoU of the
two outlines, and the run exits with 1.

Run it on a branch before its changes land (``--old main``) or against the commit before
them. ``--old HEAD`` measures the noise (the ratios should be about 1).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from types import ModuleType

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import assist as bench  # benchmarks/assist.py: the simulated user

from cepb_annotate.assist.propose import Proposal, propose
from cepb_annotate.core.outlines import outline_to_geometry

REPO = Path(__file__).resolve().parent.parent
OLD_PACKAGE = "cepb_assist_old"


def load_old(revision: str, folder: Path) -> ModuleType:
    """The assist of ``revision`` as the package :data:`OLD_PACKAGE` (its ``propose`` module)."""
    data = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", revision, "cepb_annotate/assist"],
                          check=True, capture_output=True).stdout
    target = folder / OLD_PACKAGE
    target.mkdir()
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        for member in tar.getmembers():
            if not member.isfile() or not member.name.endswith(".py"):
                continue
            src = tar.extractfile(member)
            assert src is not None
            text = re.sub(r"\bcepb_annotate\.assist\b", OLD_PACKAGE, src.read().decode("utf-8"))
            (target / Path(member.name).name).write_text(text, encoding="utf-8")
    sys.path.insert(0, str(folder))
    return importlib.import_module(f"{OLD_PACKAGE}.propose")


@dataclass
class Call:
    rgb: np.ndarray
    kwargs: dict[str, object]
    new: Proposal


@dataclass
class Times:
    old: list[float] = field(default_factory=list)
    new: list[float] = field(default_factory=list)
    old_cpu: float = 0.0
    """CPU seconds of the process (every thread) over the old revision's proposals..."""
    new_cpu: float = 0.0
    """...and over this checkout's."""
    differ: list[str] = field(default_factory=list)


def record(conditions: Sequence[str], subsets: Sequence[object], first: int, scenes: int, seed: int) -> dict[str, list[Call]]:
    """Every one-click proposal of the simulated user, per condition (this checkout's assist)."""
    out: dict[str, list[Call]] = {}
    for condition in conditions:
        calls: list[Call] = []

        def recording(rgb: np.ndarray, _calls: list[Call] = calls, **kwargs: object) -> Proposal:
            p = propose(rgb, **kwargs)  # type: ignore[arg-type]
            _calls.append(Call(rgb, dict(kwargs), p))
            return p

        for subset in subsets:
            for index in range(first, first + scenes):
                bench.run_scene(subset, index, condition, False, seed, proposer=recording)
        out[condition] = calls
    return out


def same(a: Proposal, b: Proposal) -> bool:
    """Whether two proposals are the same but for their time."""
    names = ("outline", "visible", "pose", "visible_only", "agreement", "confidence", "warnings", "px_per_mm",
             "scale_source")
    if any(getattr(a, n) != getattr(b, n) for n in names):
        return False
    ca, cb = a.candidates, b.candidates
    return len(ca) == len(cb) and all((x.pose, x.outline, x.agreement, x.score) == (y.pose, y.outline, y.agreement, y.score)
                                      for x, y in zip(ca, cb, strict=True))


def timed(fn: Callable[..., Proposal], call: Call) -> tuple[float, float, Proposal]:
    """The proposal's wall-clock seconds, the process's CPU seconds, and the proposal."""
    cpu, start = time.process_time(), time.perf_counter()
    p = fn(call.rgb, **call.kwargs)
    return time.perf_counter() - start, time.process_time() - cpu, p


def compare(old: Callable[..., Proposal], calls: Sequence[Call]) -> Times:
    """Each proposal made by ``old`` and by this checkout, in turn (the old revision's
    proposals have the same fields as this one's :class:`Proposal`, of its own class)."""
    t = Times()
    for k, call in enumerate(calls):
        runs = [("old", old), ("new", propose)] if k % 2 == 0 else [("new", propose), ("old", old)]
        got: dict[str, Proposal] = {}
        for name, fn in runs:
            seconds, cpu, got[name] = timed(fn, call)
            getattr(t, name).append(seconds)
            setattr(t, f"{name}_cpu", getattr(t, f"{name}_cpu") + cpu)
        new = got["new"]
        if not same(got["old"], new) or not same(new, call.new):
            ga, gb = outline_to_geometry(got["old"].outline), outline_to_geometry(new.outline)
            union = ga.union(gb).area
            t.differ.append(f"proposal {k}: outline IoU old/new {ga.intersection(gb).area / union if union else 1.0:.4f}")
    return t


def pct(v: Sequence[float], q: float) -> float:
    return float(np.percentile(v, q))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="main", help="the git revision to compare with (default main)")
    ap.add_argument("--conditions", default="no-depth,floor,depth", help="of " + ", ".join(bench.CONDITIONS))
    ap.add_argument("--subsets", default="1,2,3,4")
    ap.add_argument("--first", type=int, default=2, help="the first scene of each subset (default 2: held-out scenes)")
    ap.add_argument("--scenes", type=int, default=2, help="scenes per subset (default 2)")
    ap.add_argument("--seed", type=int, default=bench.SEED)
    args = ap.parse_args(argv)
    subsets: list[object] = [s if s == "full" else int(s) for s in args.subsets.split(",")]
    conditions = args.conditions.split(",")
    with tempfile.TemporaryDirectory(prefix="cepb-assist-old-") as tmp:
        old = load_old(args.old, Path(tmp)).propose
        load = os.getloadavg()
        started = time.perf_counter()
        calls = record(conditions, subsets, args.first, args.scenes, args.seed)
        print(f"old: {args.old}; new: this checkout; scenes {args.first}-{args.first + args.scenes - 1} of subsets "
              f"{args.subsets}, seed {args.seed}; load average {load[0]:.1f} before")
        print(f"{'condition':<16} {'n':>4} {'old p50':>8} {'old p95':>8} {'new p50':>8} {'new p95':>8} "
              f"{'p50 x':>6} {'p95 x':>6} {'med x':>6} {'cpu x':>6} {'same':>6}")
        failed = False
        for condition in conditions:
            t = compare(old, calls[condition])
            n = len(t.new)
            if not n:
                continue
            ratios = [a / b for a, b in zip(t.old, t.new, strict=True) if b > 0]
            print(f"{condition:<16} {n:>4} {pct(t.old, 50):>8.3f} {pct(t.old, 95):>8.3f} {pct(t.new, 50):>8.3f} "
                  f"{pct(t.new, 95):>8.3f} {pct(t.old, 50) / pct(t.new, 50):>6.2f} {pct(t.old, 95) / pct(t.new, 95):>6.2f} "
                  f"{statistics.median(ratios):>6.2f} {t.old_cpu / max(t.new_cpu, 1e-9):>6.2f} "
                  f"{n - len(t.differ):>3}/{n}", flush=True)
            for line in t.differ:
                print(f"  {condition}: {line}")
            failed |= bool(t.differ)
        load = os.getloadavg()
        print(f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} after ({time.perf_counter() - started:.0f} s)")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
