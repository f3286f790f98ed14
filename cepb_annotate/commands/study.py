"""``cepb-annotate study --subset K|full|all --scenes N [--seed S] [-o DIR]``: the difficulty study.

Generates N synthetic scenes per subset (geometry only: the same nearest-surface ranks
as the rendered scenes, computed where silhouettes overlap), prints the mean, standard
deviation and percentiles of γ and of the scene difficulty D per subset, and with
``-o`` writes ``study_stats.json`` (the format of the packaged statistics),
``scenes.csv`` (γ and D of every scene), ``difficulty.png`` (D per subset, like the
paper's Fig. 4) and ``gamma.png``.

Both cores are used (``--workers``); the scenes are split into chunks of consecutive
indices, so the numbers are the same for any number of workers. Ctrl-C stops the
workers and reports what was finished, and so does a SIGTERM (``kill PID``).

The throw model's parameters (``--floor``, ``--spread``, ``--landing-spots``,
``--slide-steps``, ``--slide-mm``) can be varied to see what drives the clutter; the
packaged statistics use the defaults. The model is not calibrated to real trials.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any, Iterable, Sequence

from cepb_annotate.commands._common import write_file
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import SUBSETS, read_subset
from cepb_annotate.synth.generator import DEFAULT_THROW, Throw
from cepb_annotate.synth.study import PERCENTILES, StudyResult, collect, jobs, scene_chunk, subset_key
from cepb_annotate.synth.plot import histogram_png

HELP = (
    "Study how cluttered random throws of each subset are: gamma and scene difficulty "
    "statistics over many synthetic scenes (the counterpart of the paper's Fig. 4)."
)

CHUNK = 25
MAX_SCENES = 1_000_000


def study_subsets(text: str) -> tuple[Any, ...]:
    if text.strip().lower() == "all":
        return SUBSETS
    try:
        return (read_subset(text),)
    except CepbError:
        raise argparse.ArgumentTypeError(f"a subset is 1, 2, 3, 4, full or all, got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--subset", type=study_subsets, required=True,
                        help="1, 2, 3, 4, full (40 objects) or all (1-4 and full)")
    parser.add_argument("--scenes", type=int, default=5000, help="scenes per subset (default 5000, as the paper)")
    parser.add_argument("--full-scenes", type=int, default=None,
                        help="scenes of the full set, which are several times slower (default: --scenes)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="processes to use (default: one per core)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="folder for study_stats.json, scenes.csv, difficulty.png and gamma.png")
    model = parser.add_argument_group(
        "throw model", "what the random throws assume (defaults: the model of docs/synthetic.md; it is not "
        "calibrated to real trials)")
    model.add_argument("--floor", type=floor_arg, default=None, metavar="LxW",
                       help="the box's inner floor in mm, e.g. 560x390 (default: the shape table's box)")
    model.add_argument("--spread", type=float, default=DEFAULT_THROW.spread,
                       help="share of the floor the landing spots are drawn from, about its centre (default 1)")
    model.add_argument("--landing-spots", type=int, default=DEFAULT_THROW.landing_spots,
                       help="random spots tried per object, it lands on the lowest (default 3)")
    model.add_argument("--slide-steps", type=int, default=DEFAULT_THROW.slide_steps,
                       help="random moves down the pile after landing (default 12)")
    model.add_argument("--slide-mm", type=float, default=DEFAULT_THROW.slide_mm,
                       help="standard deviation of each move, mm (default 25)")


def floor_arg(text: str) -> tuple[float, float]:
    """``560x390``: length x width in mm."""
    parts = text.lower().replace(" ", "").split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"a floor is LENGTHxWIDTH in mm, e.g. 560x390, got {text!r}") from None


class _Progress:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, total: int):
        self.total, self.done, self.start = total, 0, time.monotonic()
        self.live = sys.stderr.isatty()

    def add(self, n: int) -> None:
        self.done += n
        if not self.live:
            return
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        filled = int(30 * self.done / self.total)
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} scenes"
                         f"  {rate:.0f}/s  {eta:.0f} s left ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.live:
            sys.stderr.write("\n")


def _quiet_worker(parent: int) -> None:
    """A worker leaves stopping to the parent: Ctrl-C at a terminal goes to the whole
    process group, and only the parent handles it (it then ends the workers, whose
    SIGTERM ends them silently). A worker whose parent dies without ending it (killed
    outright) is sent SIGTERM by the kernel where it can (Linux) instead of working on
    and failing to hand its chunk back."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the above
        os._exit(0)


_PR_SET_PDEATHSIG = 1


def _stop_on_sigterm(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


class _Interruptible:
    """While the study runs, a SIGTERM (``kill PID``) stops it as Ctrl-C does: the
    workers are ended and the finished chunks reported. Outside the main thread (where
    signal handlers cannot be set) nothing changes."""

    def __enter__(self) -> None:
        self.previous: Callable[[int, FrameType | None], object] | int | None = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGTERM, _stop_on_sigterm)

    def __exit__(self, *exc: object) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGTERM, self.previous)


def compute(subsets: Sequence[Any], scenes: int | dict[str, int], seed: int, workers: int,
            progress: _Progress | None = None, throw: Throw = DEFAULT_THROW) -> StudyResult:
    """Run the study; on Ctrl-C, stop the workers and return the finished chunks."""
    work = jobs(subsets, scenes, seed, CHUNK, throw)
    done: list = []
    interrupted = False
    with _Interruptible():
        if workers <= 1:
            try:
                for job in work:
                    done.append(scene_chunk(job))
                    if progress:
                        progress.add(job[3])
            except KeyboardInterrupt:
                interrupted = True
            return collect(subsets, scenes, seed, done, interrupted, throw)
        pool = None
        try:
            pool = multiprocessing.get_context().Pool(workers, initializer=_quiet_worker, initargs=(os.getpid(),))
            for result in pool.imap_unordered(scene_chunk, work):
                done.append(result)
                if progress:
                    progress.add(len(result[2]))
            pool.close()
        except KeyboardInterrupt:
            interrupted = True
            if pool is not None:
                pool.terminate()
        finally:
            if pool is not None:
                pool.join()
    return collect(subsets, scenes, seed, done, interrupted, throw)


def _rows(result: StudyResult, key: str) -> Iterable[str]:
    head = f"{'subset':>7} {'scenes':>7} {'mean':>7} {'sd':>7} " + " ".join(f"{'p' + str(p):>7}" for p in PERCENTILES)
    yield head
    for s in result.subsets:
        if not s.gammas:
            yield f"{s.subset!s:>7} {0:>7}  (no scenes finished)"
            continue
        st = s.as_dict()[key]
        yield (f"{s.subset!s:>7} {len(s.gammas):>7} {st['mean']:>7.3f} {st['sd']:>7.3f} "
               + " ".join(f"{st['p' + str(p)]:>7.3f}" for p in PERCENTILES))


def report(result: StudyResult) -> str:
    lines = []
    if result.throw != DEFAULT_THROW:
        changed = {k: v for k, v in result.throw.as_dict().items() if v != DEFAULT_THROW.as_dict()[k]}
        lines += ["throw model: " + ", ".join(f"{k} {v}" for k, v in changed.items()), ""]
    lines += ["clutter factor gamma (convention " + result.convention.name + ")"]
    lines += list(_rows(result, "gamma"))
    lines += ["", "scene difficulty D = (1 + gamma) * sum of difficulties"]
    lines += list(_rows(result, "difficulty"))
    return "\n".join(lines)


def write_outputs(result: StudyResult, folder: Path) -> list[Path]:
    named = [(("subset " + str(s.subset)) if s.subset != "full" else "full set", s) for s in result.subsets if s.gammas]
    written = [write_file(folder / "study_stats.json",
                            (json.dumps(result.as_dict(), indent=1) + "\n").encode("utf-8"))]
    rows = ["subset,scene,gamma,difficulty"] + [
        f"{s.subset},{i},{g!r},{d!r}" for s in result.subsets for i, (g, d) in enumerate(zip(s.gammas, s.difficulties))
    ]
    written.append(write_file(folder / "scenes.csv", ("\n".join(rows) + "\n").encode("utf-8")))
    subsets_only = [(n, s) for n, s in named if s.subset != "full"] or named
    def per_subset(studies: Sequence[Any]) -> str:
        counts = sorted({len(s.gammas) for s in studies if s.subset != "full"})
        full = [len(s.gammas) for s in studies if s.subset == "full"]
        head = f"{counts[0]} synthetic scenes per subset" if len(counts) == 1 else "synthetic scenes"
        if full and (not counts or full[0] != counts[0]):
            head = f"{head}, {full[0]} of the full set" if counts else f"{full[0]} synthetic scenes"
        return head

    if subsets_only:
        written.append(write_file(folder / "difficulty.png", histogram_png(
            [(n, s.difficulties) for n, s in subsets_only],
            title=f"Scene difficulty of random throws ({per_subset([s for _, s in subsets_only])})",
            xlabel="scene difficulty D = (1 + gamma) * sum of the objects' difficulties")))
    if named:
        written.append(write_file(folder / "gamma.png", histogram_png(
            [(n, s.gammas) for n, s in named],
            title=f"Clutter factor of random throws ({per_subset([s for _, s in named])})",
            xlabel="clutter factor gamma (mean of g over the objects)")))
    return written


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.scenes <= MAX_SCENES:
        raise CepbError(f"--scenes must be between 1 and {MAX_SCENES}, got {args.scenes}")
    if args.full_scenes is not None and not 1 <= args.full_scenes <= MAX_SCENES:
        raise CepbError(f"--full-scenes must be between 1 and {MAX_SCENES}, got {args.full_scenes}")
    try:
        throw = Throw(floor_mm=args.floor, spread=args.spread, landing_spots=args.landing_spots,
                      slide_steps=args.slide_steps, slide_mm=args.slide_mm)
    except ValueError as e:
        raise CepbError(f"throw model: {e}") from None
    if args.workers < 1:
        raise CepbError(f"--workers must be at least 1, got {args.workers}")
    if args.output is not None and args.output.exists() and not args.output.is_dir():
        raise CepbError(f"{args.output}: not a folder")
    scenes = {subset_key(s): (args.full_scenes or args.scenes) if s == "full" else args.scenes for s in args.subset}
    progress = _Progress(sum(scenes.values()))
    started = time.monotonic()
    result = compute(args.subset, scenes, args.seed, args.workers, progress, throw)
    progress.close()
    elapsed = time.monotonic() - started
    finished = sum(len(s.gammas) for s in result.subsets)
    if result.interrupted:
        print(f"interrupted: {finished} of {progress.total} scenes finished; partial results follow", file=sys.stderr)
    print(report(result))
    print(f"\n{finished} scenes in {elapsed:.1f} s ({finished / max(elapsed, 1e-9):.0f} scenes/s, "
          f"{args.workers} worker{'s' if args.workers != 1 else ''}, seed {args.seed})")
    if args.output is not None and finished:
        for path in write_outputs(result, args.output):
            print(f"wrote {path}", file=sys.stderr)
    return 130 if result.interrupted else 0
