"""The session file: the whole editing state as JSON, exactly, undo history included.

Layout (``"cepb_session": 1``)::

    {"cepb_session": 1,
     "state": {"current", "selected", "draft", "draft_object", "uid_floor", "image_floor",
               "photos": {"<image id>": "<file in the photos folder>"}, "notes": {...},
               "vision": <image id of the Vision photo shown> | null},
     "scene": {"runs": [run index...], "convention": {...}, "details": {...}, "extra": {...},
               "phases": phases index},           # only when the scene has phase trials or configurations
     "runs": [...], "instances": [...],          # pools: each frozen value written once
     "phases": [...],                             # the intermediate phases, in the scene file's own form
     "phase_trials": [...], "attempts": [...],    # pools of the phases' undo steps (when there are any)
     "history": {"<image id>": {"undo": [step...], "redo": [step...]}},   # "-1": the intermediate phases
     "scene_file": {...}}                        # a copy in the scene-file format

Frozen values are shared between the scene and the steps of the history (a drag
changes one instance), so runs and instances are written once into pools and referred
to by index. The pools keep outlines exactly as edited (vertex numbers included);
``scene_file`` is a copy written with :func:`cepb_annotate.formats.scene_file.scene_file_to_dict`
for anyone rescuing work by hand (take that block and save it as a scene file); restore
does not read it (and it is written without the schema check, which would cost more
than the rest of a small session's save).

Saving is fast however long the history: :func:`encode_bytes` takes an :class:`EncodeCache`,
which keeps each instance's JSON text from the previous save (by identity: instances
are frozen); only instances new since then are encoded, and the pool of instances is
joined from their texts.

The intermediate phases (Vision and Picking trials, the configuration lists) are written
by the scene file's own codec: each ``phases`` entry is what
:func:`~cepb_annotate.formats.scene_file.scene_file_to_dict` writes for a scene file holding
only them, read back with :func:`~cepb_annotate.formats.scene_file.scene_file_from_dict`, so
the session file keeps every field the scene file has, by the same rules (a Vision
instance comes back as the scene file reads it: numbered and repaired as filed). The
edits of the phases are undo steps of the history ``"-1"``; a step's ``phase_trial`` and
``insert_phase_trial`` are ``[index in the scene's phase trials, entry of the
phase_trials pool]`` (a Picking trial with its attempts in the ``attempts`` pool, each
written once; a Vision trial as a ``phases`` entry), ``drop_phase_trial`` an index, and
``configurations`` a ``phases`` entry (null: no list); ``phase_details`` (in ``scene`` and
in a step) is each phase's own video and times as the scene file writes them. A
trial's pick sequence, placing order and overrides are kept in its pooled run. A
session file written before these were kept still loads (it has none of them).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Callable, Generic, Mapping, TypeVar

from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.session.history import Phases, Snapshot, Step
from cepb_annotate.formats.scene_file import scene_file_from_dict, scene_file_to_dict
from cepb_annotate.formats.json_docs import parse_json
from cepb_annotate.core.model import (
    Attempt,
    Configurations,
    Convention,
    Image,
    Instance,
    PhaseTestDetails,
    PhaseTrial,
    PickingTrial,
    Point,
    Run,
    SceneFile,
    SubmissionDetails,
    thaw,
)

SESSION_FORMAT = 1



@dataclass(frozen=True)
class SessionState:
    """What a session file holds, decoded."""

    scene_file: SceneFile
    current: int = 0
    selected: str | None = None
    draft: tuple[Point, ...] | None = None
    draft_object: int | None = None
    uid_floor: int = 0
    image_floor: int = 0
    photo_files: Mapping[int, str] = field(default_factory=dict)
    """Image id -> file name inside the photos folder."""
    notes: Mapping[int, tuple[str, ...]] = field(default_factory=dict)
    histories: Mapping[int, tuple[tuple[Step, ...], tuple[Step, ...]]] = field(default_factory=dict)
    """Image id -> (undo steps oldest first, redo steps)."""
    vision: int | None = None
    """The image id of the Vision photo shown instead of the current trial (None: none was)."""


def _json(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


class EncodeCache:
    """The JSON text of each instance written by the last save, by identity (see the module docstring)."""

    def __init__(self) -> None:
        self.instances: dict[int, tuple[Instance, str]] = {}


E = TypeVar("E")


class _Pool(Generic[E]):
    """Entries written once each, found again by the identity of what they encode (the
    objects are held, so an id is never reused while the pool lives)."""

    def __init__(self) -> None:
        self.entries: list[E] = []
        self._index: dict[tuple[int, ...], tuple[tuple[object, ...], int]] = {}

    def index(self, of: tuple[object, ...], make: Callable[[], E]) -> int:
        """The position of the entry of ``of``, made by ``make`` the first time."""
        key = tuple(id(o) for o in of)
        hit = self._index.get(key)
        if hit is not None and all(a is b for a, b in zip(hit[0], of)):
            return hit[1]
        self.entries.append(make())
        self._index[key] = (of, len(self.entries) - 1)
        return len(self.entries) - 1


class _Pools:
    """Runs, instances, phase data and attempts, each written once, by identity."""

    def __init__(self, cache: EncodeCache) -> None:
        self.cache = cache
        self.used: dict[int, tuple[Instance, str]] = {}
        """The instances of this save (the cache of the next)."""
        self._runs: _Pool[dict[str, Any]] = _Pool()
        self._instances: _Pool[str] = _Pool()
        self._phases: _Pool[dict[str, Any]] = _Pool()
        self._phase_trials: _Pool[dict[str, Any]] = _Pool()
        self._attempts: _Pool[dict[str, Any]] = _Pool()
        self.runs, self.phases = self._runs.entries, self._phases.entries
        self.instances = self._instances.entries
        """The pool of instances, as JSON texts."""
        self.phase_trials, self.attempts = self._phase_trials.entries, self._attempts.entries

    def phase(self, phases: Phases) -> int | None:
        """The phase trials and configurations, in the scene file's form (None: there are none)."""
        trials, configurations = phases
        if not trials and not configurations.names and configurations.imported_from is None:
            return None
        return self._phases.index((trials, configurations), lambda: scene_file_to_dict(
            SceneFile(phase_trials=trials, configurations=configurations)))

    def phase_trial(self, trial: PhaseTrial) -> int:
        """A trial of the intermediate phases, written once: a Picking trial with its attempts
        pooled (an edit of one attempt adds one attempt), a Vision trial in the scene file's form."""
        def make() -> dict[str, Any]:
            if isinstance(trial, PickingTrial):
                return {"phase": trial.phase, "subset": trial.subset, "elapsed_s": trial.elapsed_s,
                        "attempts": [self.attempt(a) for a in trial.attempts]}
            return {"vision": self.phase(((trial,), Configurations()))}
        return self._phase_trials.index((trial,), make)

    def attempt(self, a: Attempt) -> int:
        return self._attempts.index((a,), lambda: {
            "catalog_id": a.catalog_id, "position": a.position, "configuration": a.configuration,
            "outcome": a.outcome, "time_s": a.time_s, "note": a.note})

    def instance(self, inst: Instance) -> int:
        def make() -> str:
            known = self.cache.instances.get(id(inst))
            if known is not None and known[0] is inst:
                text = known[1]
            else:
                text = _json({
                    "uid": inst.uid, "label": inst.label,
                    "outline": [[[list(p) for p in ring] for ring in part] for part in inst.outline],
                    "depth": inst.depth, "hidden": inst.hidden, "catalog_id": inst.catalog_id,
                    "attributes": thaw(inst.attributes),
                })  # fmt: skip
            self.used[id(inst)] = (inst, text)
            return text
        return self._instances.index((inst,), make)

    def run(self, run: Run) -> int:
        def make() -> dict[str, Any]:
            image = run.image
            out: dict[str, Any] = {
                "image": {"id": image.id, "file_name": image.file_name, "width": image.width, "height": image.height},
                "instances": [self.instance(i) for i in run.instances],
                "outcomes": thaw(run.outcomes) if run.outcomes is not None else None,
                "elapsed_s": run.elapsed_s, "stage": run.stage, "subset": run.subset, "extra": thaw(run.extra),
            }  # fmt: skip
            if run.sequence is not None:
                out["sequence"] = list(run.sequence)
            if run.placed_order is not None:
                out["placed_order"] = list(run.placed_order)
            if run.sequence_overrides:
                out["sequence_overrides"] = thaw(run.sequence_overrides)
            return out
        return self._runs.index((run,), make)


def _convention(c: Convention) -> dict[str, str]:
    return {k: v for k, v in c.as_dict().items() if k != "name"}


def _snapshot(s: Snapshot, pools: _Pools) -> dict[str, Any]:
    out: dict[str, Any] = {
        "selected": s.selected,
        "draft": [list(p) for p in s.draft] if s.draft is not None else None,
        "draft_object": s.draft_object,
    }
    if s.run is not None:
        out["run"] = pools.run(s.run)
    if s.convention is not None:
        out["convention"] = _convention(s.convention)
    if s.details is not None:
        out["details"] = thaw(s.details.values)
    if s.insert_run is not None:
        out["insert_run"] = [s.insert_run[0], pools.run(s.insert_run[1])]
    if s.drop_run is not None:
        out["drop_run"] = s.drop_run
    if s.phase_trial is not None:
        out["phase_trial"] = [s.phase_trial[0], pools.phase_trial(s.phase_trial[1])]
    if s.insert_phase_trial is not None:
        out["insert_phase_trial"] = [s.insert_phase_trial[0], pools.phase_trial(s.insert_phase_trial[1])]
    if s.drop_phase_trial is not None:
        out["drop_phase_trial"] = s.drop_phase_trial
    if s.configurations is not None:
        out["configurations"] = pools.phase(((), s.configurations))  # None: no configuration list
    if s.phase_details is not None:
        out["phase_details"] = thaw(s.phase_details.values)
    return out


def encode(state: SessionState) -> dict[str, Any]:
    """The session file's content, as a document (what :func:`encode_bytes` writes)."""
    doc: dict[str, Any] = json.loads(encode_bytes(state))
    return doc


def to_bytes(doc: Mapping[str, Any]) -> bytes:
    """A session file's document as its bytes."""
    return _json(doc).encode("utf-8")


def encode_bytes(state: SessionState, cache: EncodeCache | None = None) -> bytes:
    """The session file's bytes (only reads frozen values; ``cache`` is updated for the next save)."""
    cache = cache if cache is not None else EncodeCache()
    pools = _Pools(cache)
    scene = state.scene_file
    scene_block: dict[str, Any] = {
        "runs": [pools.run(r) for r in scene.runs],
        "convention": _convention(scene.convention),
        "details": thaw(scene.details.values),
        "extra": thaw(scene.extra),
    }
    phases = pools.phase((scene.phase_trials, scene.configurations))
    if phases is not None:
        scene_block["phases"] = phases
    if scene.phase_details.values:
        scene_block["phase_details"] = thaw(scene.phase_details.values)
    doc: dict[str, Any] = {
        "cepb_session": SESSION_FORMAT,
        "state": {
            "current": state.current,
            "selected": state.selected,
            "draft": [list(p) for p in state.draft] if state.draft is not None else None,
            "draft_object": state.draft_object,
            "uid_floor": state.uid_floor,
            "image_floor": state.image_floor,
            "photos": {str(k): v for k, v in state.photo_files.items()},
            "notes": {str(k): list(v) for k, v in state.notes.items()},
            "vision": state.vision,
        },
        "scene": scene_block,
        "history": {
            str(image_id): {"undo": [_step(s, pools) for s in undo], "redo": [_step(s, pools) for s in redo]}
            for image_id, (undo, redo) in state.histories.items()
        },
    }
    doc["runs"], doc["phases"] = pools.runs, pools.phases
    if pools.phase_trials:
        doc["phase_trials"], doc["attempts"] = pools.phase_trials, pools.attempts
    try:
        doc["scene_file"] = scene_file_to_dict(scene, checked=False)
    except CepbError:
        doc["scene_file"] = None  # only a convenience copy; the exact state is above
    cache.instances = pools.used
    head = _json(doc)  # then the pool of instances, joined from their texts
    return f'{head[:-1]},"instances":[{",".join(pools.instances)}]}}'.encode()


def _step(s: Step, pools: _Pools) -> dict[str, Any]:
    return {"label": s.label, "before": _snapshot(s.before, pools), "after": _snapshot(s.after, pools)}




# --- decoding --------------------------------------------------------------------------


class _Decoder:
    """Turns the JSON back into frozen values; any inconsistency is a located FormatError."""

    def __init__(self, doc: Mapping[str, Any], source: str):
        self.doc, self.source = doc, source
        self._runs: dict[int, Run] = {}
        self._insts: dict[int, Instance] = {}
        self._phases: dict[int, Phases] = {}
        self._trials: dict[int, PhaseTrial] = {}

    def fail(self, location: str, message: str, value: Any = FormatError._MISSING) -> FormatError:
        return FormatError(self.source, location, message, value)

    def instance(self, k: Any, where: str) -> Instance:
        if k not in self._insts:
            try:
                d = self.doc["instances"][k]
                outline = tuple(
                    tuple(tuple((float(p[0]), float(p[1])) for p in ring) for ring in part) for part in d["outline"]
                )
                self._insts[k] = Instance(
                    uid=str(d["uid"]), label=str(d["label"]), outline=outline, depth=d["depth"],
                    hidden=bool(d["hidden"]), catalog_id=d["catalog_id"], attributes=d["attributes"] or {},
                )  # fmt: skip
            except (KeyError, IndexError, TypeError, ValueError) as e:
                raise self.fail(f"instances[{k}]", f"not a valid instance ({e})", where) from None
        return self._insts[k]

    def run(self, k: Any, where: str) -> Run:
        if k not in self._runs:
            try:
                d = self.doc["runs"][k]
                image = Image(int(d["image"]["id"]), str(d["image"]["file_name"]), int(d["image"]["width"]),
                              int(d["image"]["height"]))  # fmt: skip
                self._runs[k] = Run(
                    image=image, instances=tuple(self.instance(i, f"runs[{k}]") for i in d["instances"]),
                    outcomes=d["outcomes"], elapsed_s=d["elapsed_s"], stage=d["stage"], subset=d["subset"],
                    extra=d["extra"] or {}, sequence=d.get("sequence"), placed_order=d.get("placed_order"),
                    sequence_overrides=d.get("sequence_overrides") or {},
                )  # fmt: skip
            except FormatError:
                raise
            except (KeyError, IndexError, TypeError, ValueError) as e:
                raise self.fail(f"runs[{k}]", f"not a valid trial ({e})", where) from None
        return self._runs[k]

    def phase(self, k: Any, where: str) -> Phases:
        """A ``phases`` entry, read by the scene file's reader (its errors located inside it)."""
        if k not in self._phases:
            try:
                entry = self.doc["phases"][k]
            except (KeyError, IndexError, TypeError) as e:
                raise self.fail(where, f"no phases entry {k!r} ({e})") from None
            try:
                scene, _ = scene_file_from_dict(entry, source=self.source)
            except FormatError as e:
                raise self.fail(f"phases[{k}].{e.location}".rstrip("."), e.message,
                                *((e.value,) if e.has_value else ())) from None
            self._phases[k] = (scene.phase_trials, scene.configurations)
        return self._phases[k]

    def phase_trial(self, k: Any, where: str) -> PhaseTrial:
        """A ``phase_trials`` entry (an undo step's trial of the intermediate phases)."""
        if k not in self._trials:
            try:
                d = self.doc["phase_trials"][k]
                if "vision" in d:
                    (trial,) = self.phase(d["vision"], f"phase_trials[{k}]")[0]
                else:
                    attempts = []
                    for n in d["attempts"]:
                        a = self.doc["attempts"][n]
                        attempts.append(Attempt(catalog_id=a["catalog_id"], position=a["position"],
                                                configuration=a["configuration"], outcome=a["outcome"],
                                                time_s=a["time_s"], note=a["note"]))
                    trial = PickingTrial(phase=d["phase"], attempts=tuple(attempts), subset=d["subset"],
                                         elapsed_s=d["elapsed_s"])
            except FormatError:
                raise
            except (CepbError, KeyError, IndexError, TypeError, ValueError) as e:
                raise self.fail(f"phase_trials[{k}]", f"not a valid phase trial ({e})", where) from None
            self._trials[k] = trial
        return self._trials[k]

    def phase_details(self, d: Any, where: str) -> PhaseTestDetails:
        """Each phase's own video and times (``{}``: none)."""
        try:
            return PhaseTestDetails(d)
        except (CepbError, AttributeError, TypeError) as e:
            raise self.fail(where, f"not valid details of the phases ({e})") from None

    def snapshot(self, d: Mapping[str, Any], where: str) -> Snapshot:
        try:
            return Snapshot(
                selected=d["selected"],
                draft=_points(d["draft"]),
                draft_object=d["draft_object"],
                run=self.run(d["run"], where) if "run" in d else None,
                convention=Convention(**d["convention"]) if "convention" in d else None,
                details=SubmissionDetails(d["details"]) if "details" in d else None,
                insert_run=(int(d["insert_run"][0]), self.run(d["insert_run"][1], where)) if "insert_run" in d else None,
                drop_run=int(d["drop_run"]) if "drop_run" in d else None,
                phase_trial=(int(d["phase_trial"][0]), self.phase_trial(d["phase_trial"][1], where))
                if "phase_trial" in d else None,
                insert_phase_trial=(int(d["insert_phase_trial"][0]), self.phase_trial(d["insert_phase_trial"][1], where))
                if "insert_phase_trial" in d else None,
                drop_phase_trial=int(d["drop_phase_trial"]) if "drop_phase_trial" in d else None,
                configurations=(self.phase(d["configurations"], where)[1] if d["configurations"] is not None
                                else Configurations()) if "configurations" in d else None,
                phase_details=self.phase_details(d["phase_details"], where) if "phase_details" in d else None,
            )
        except FormatError:
            raise
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise self.fail(where, f"not a valid undo step ({e})") from None

    def state(self) -> SessionState:
        doc = self.doc
        try:
            st, sc = doc["state"], doc["scene"]
            trials, configurations = self.phase(sc["phases"], "scene.phases") if "phases" in sc else ((), Configurations())
            scene = SceneFile(
                runs=tuple(self.run(k, f"scene.runs[{n}]") for n, k in enumerate(sc["runs"])),
                convention=Convention(**sc["convention"]),
                details=SubmissionDetails(sc["details"]),
                extra=sc["extra"] or {},
                phase_trials=trials,
                configurations=configurations,
                phase_details=self.phase_details(sc.get("phase_details") or {}, "scene.phase_details"),
            )
            histories = {}
            for key, h in doc["history"].items():
                steps = {
                    side: tuple(
                        Step(str(s["label"]), self.snapshot(s["before"], f"history.{key}.{side}[{n}].before"),
                             self.snapshot(s["after"], f"history.{key}.{side}[{n}].after"))
                        for n, s in enumerate(h[side])
                    )
                    for side in ("undo", "redo")
                }
                histories[int(key)] = (steps["undo"], steps["redo"])
            return SessionState(
                scene_file=scene, current=int(st["current"]), selected=st["selected"], draft=_points(st["draft"]),
                draft_object=st["draft_object"], uid_floor=int(st["uid_floor"]), image_floor=int(st["image_floor"]),
                photo_files={int(k): str(v) for k, v in st["photos"].items()},
                notes={int(k): tuple(str(t) for t in v) for k, v in st["notes"].items()},
                histories=histories, vision=_image_id(st.get("vision")),
            )  # fmt: skip
        except FormatError:
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
            raise self.fail("", f"not a complete session file ({type(e).__name__}: {e})") from None


def _image_id(value: Any) -> int | None:
    """The shown Vision photo's image id (files written before it was kept have none)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"state.vision is an image id, got {value!r}")
    return value


def _points(value: Any) -> tuple[Point, ...] | None:
    return None if value is None else tuple((float(p[0]), float(p[1])) for p in value)


def decode(data: bytes, *, source: str) -> SessionState:
    """Parse a session file; :class:`FormatError` names the file and what is wrong."""
    try:
        doc = parse_json(data, source=source)  # strict: no NaN or infinities, located errors
    except FormatError as e:
        raise FormatError(source, e.location, f"not a session file: {e.message}") from None
    if not isinstance(doc, dict) or "cepb_session" not in doc:
        raise FormatError(source, "", 'not a session file (no "cepb_session" key)')
    if doc["cepb_session"] != SESSION_FORMAT:
        raise FormatError(source, "cepb_session", f"session file format {SESSION_FORMAT} is supported",
                          doc["cepb_session"])  # fmt: skip
    return _Decoder(doc, source).state()

