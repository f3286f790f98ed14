"""Frozen domain values: what a scene file holds, independent of any file format.

Everything here is a frozen dataclass. Derived numbers (occluded fractions, scores)
are never stored here; :mod:`cepb_annotate.core.scoring` computes them. Change a value with
:func:`dataclasses.replace`; undo is then a list of old values.

Coordinates are full-resolution photo pixels, x to the right, y down, with pixel
``i`` spanning ``[i, i + 1)`` (the COCO convention).

Glossary (see the README): a *Run* is one trial of a final phase test (its starting
photo, the *Instances* outlined on it, and the outcome); a *Vision trial* and a *Picking
trial* are the trials of the intermediate *phases* (configuration photos with their
labelled instance and the system's *Prediction*; *Attempts*); a *Scene file* holds them
all plus the *Configurations*, the *Convention* and the *Submission details*.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from types import MappingProxyType
from collections.abc import Iterable
from typing import Any, Literal, Mapping, SupportsFloat, cast, get_args

from cepb_annotate.core.errors import CepbError, InvalidValue

Point = tuple[float, float]
Ring = tuple[Point, ...]
"""A closed ring given open: the first point is not repeated; at least 3 points."""
Part = tuple[Ring, ...]
"""One connected piece: the exterior ring first, then its holes."""
Outline = tuple[Part, ...]
"""An object's full (amodal) silhouette: one or more parts. ``()`` means nothing is drawn."""

Outcome = Literal[
    "placed",
    "not_attempted",
    "path_planning_failed",
    "path_not_followed",
    "grasp_failed",
    "dropped",
    "fell_or_broke",
    "system_blocked",
    "wrong_detection",
    "sequence_not_respected",
]
OUTCOMES: tuple[str, ...] = get_args(Outcome)

OUTCOME_TEXT: Mapping[str, str] = MappingProxyType(
    {
        "placed": "picked and placed on working table B",
        "not_attempted": "not attempted (the run ended first)",
        "path_planning_failed": "path planning not computed",
        "path_not_followed": "hardware could not follow the path",
        "grasp_failed": "end-effector could not grasp",
        "dropped": "object dropped before placing",
        "fell_or_broke": "object fell off the table or broke",
        "system_blocked": "system blocked (ten attempts without progress)",
        "wrong_detection": "wrong detection: the vision part could not find the pose (Stage 2)",
        "sequence_not_respected": "sequence not respected (Stage 3)",
    }
)
"""The failure causes of the spec, in the words a submission uses."""

FAILURE_CAUSES: tuple[str, ...] = tuple(o for o in OUTCOMES if o not in ("placed", "not_attempted"))

Stage = Literal["clutter", "unknown_clutter", "sequential"]
"""The final phase tests: the phases whose trials are :class:`Run` values (one starting photo)."""
STAGES: tuple[str, ...] = get_args(Stage)
STAGE_TEXT: Mapping[str, str] = MappingProxyType(
    {
        "clutter": "Stage 1, final phase test (Clutter)",
        "unknown_clutter": "Stage 2, final phase test (UnknownClutter)",
        "sequential": "Stage 3, final phase test (Sequential)",
    }
)

Phase = Literal["vision", "picking", "clutter", "unknown_picking", "unknown_clutter", "sequential"]
"""Every phase of every stage, in the benchmark's order; each has its own leaderboard."""
PHASES: tuple[str, ...] = get_args(Phase)
PickingPhase = Literal["picking", "unknown_picking"]
PICKING_PHASES: tuple[str, ...] = get_args(PickingPhase)
INTERMEDIATE_PHASES: tuple[str, ...] = ("vision", *PICKING_PHASES)
"""The phases that present the objects in isolation (formula 5 over attempts)."""
PHASE_TEXT: Mapping[str, str] = MappingProxyType(
    {
        "vision": "Stage 1, phase 1 (Vision)",
        "picking": "Stage 1, phase 2 (Picking)",
        "clutter": STAGE_TEXT["clutter"],
        "unknown_picking": "Stage 2, phase 1 (UnknownPicking)",
        "unknown_clutter": STAGE_TEXT["unknown_clutter"],
        "sequential": STAGE_TEXT["sequential"],
    }
)
PHASE_NAME: Mapping[str, str] = MappingProxyType(
    {
        "vision": "Vision",
        "picking": "Picking",
        "clutter": "Clutter",
        "unknown_picking": "UnknownPicking",
        "unknown_clutter": "UnknownClutter",
        "sequential": "Sequential",
    }
)
"""The paper's short name of each phase."""
PHASE_STAGE: Mapping[str, int] = MappingProxyType(
    {"vision": 1, "picking": 1, "clutter": 1, "unknown_picking": 2, "unknown_clutter": 2, "sequential": 3}
)

_PICK_CAUSES = (
    "path_planning_failed", "path_not_followed", "grasp_failed", "dropped", "fell_or_broke", "system_blocked",
)  # fmt: skip
PHASE_CAUSES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "picking": _PICK_CAUSES,
        "clutter": _PICK_CAUSES,
        "unknown_picking": (*_PICK_CAUSES, "wrong_detection"),
        "unknown_clutter": (*_PICK_CAUSES, "wrong_detection"),
        "sequential": (*_PICK_CAUSES, "sequence_not_respected"),
    }
)
"""The failure causes each picking phase reports (the paper adds "wrong detection" in
Stage 2 and "sequence not respected" in Stage 3). Vision failures are not recorded: they
follow from the prediction (see :mod:`cepb_annotate.core.vision`)."""

Position = Literal["middle", "front_left", "front_right", "back_left", "back_right"]
"""Where a Picking attempt puts the object in the large box: the middle or one of the four
corners, front being the side of the box nearest the robot's base."""
POSITIONS: tuple[str, ...] = get_args(Position)
POSITION_TEXT: Mapping[str, str] = MappingProxyType(
    {
        "middle": "middle of the box",
        "front_left": "front-left corner",
        "front_right": "front-right corner",
        "back_left": "back-left corner",
        "back_right": "back-right corner",
    }
)

CONFIGURATION_EXAMPLES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "box (Cheez-it Cracker box)": (
            "standing on its bottom", "standing on its top", "lying on the front", "lying on the back",
            "lying on the left side", "lying on the right side", "standing on the left side",
            "standing on the right side",
        ),
        "cylinder (Tomato Soup can)": ("standing upright", "upside down", "lying, label up", "lying, label down"),
        "two stable poses (Kong duck dog toy)": ("lying on the left side", "lying on the right side"),
    }
)
"""Fig. 2's examples of configurations, as a guide for naming an object's own: an object
symmetric along its three axes with a varied texture has many, a cylinder four, a toy with
two stable poses two."""

Subset = Literal[1, 2, 3, 4, "full"]
SUBSETS: tuple[Any, ...] = get_args(Subset)

SigmoidSign = Literal["corrected", "printed"]
GammaAggregation = Literal["mean", "sum"]
Weights = Literal["total", "parallel_jaw", "suction", "soft", "vision", "medium"]
TimeClamp = Literal["zero", "none"]


def _frozen_mapping(value: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(value or {}))


def thaw(value: Any) -> Any:
    """A plain, JSON-ready copy of a value that may hold read-only mappings or tuples."""
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [thaw(v) for v in value]
    return value


def _check_seconds(where: str, what: str, value: Any) -> None:
    if value is not None and not is_seconds(value):
        raise InvalidValue(f"{where}: {what} must be a finite number of seconds >= 0, got {value!r}")


def _check_subset(where: str, subset: Any) -> None:
    if subset is not None and (isinstance(subset, bool) or subset not in SUBSETS):
        raise InvalidValue(f"{where}: subset must be 1, 2, 3, 4 or 'full', got {subset!r}")


def _is_object_id(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def _check_object_ids(what: str, ids: tuple[Any, ...]) -> None:
    bad = [i for i in ids if not _is_object_id(i)]
    if bad:
        raise InvalidValue(f"{what}: Table I ids are whole numbers >= 1, got {bad[0]!r}")
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise InvalidValue(f"{what}: names an object twice: {', '.join(map(str, dup))}")


@dataclass(frozen=True)
class Convention:
    """Which reading of the paper's formulas produced a number.

    The default is the spec's ``cepb-2024`` convention; every other value is a named
    alternative of ``docs/metric.md`` and is recorded in every result.
    """

    sigmoid: SigmoidSign = "corrected"
    """``corrected``: g(x) = 0.5 / (1 + exp(-30 (x - 0.25))). ``printed`` uses x + 0.25
    (the paper's typo, which makes g constant)."""
    gamma: GammaAggregation = "mean"
    """``mean`` of g over the run's objects, or the prose's ``sum``."""
    weights: Weights = "total"
    """Which Table I column weighs an object; ``medium`` gives every object 2."""
    time_clamp: TimeClamp = "zero"
    """``zero`` clamps the timed score at 0; ``none`` is the printed eq. (4)."""

    def __post_init__(self) -> None:
        for f, allowed in (
            ("sigmoid", get_args(SigmoidSign)),
            ("gamma", get_args(GammaAggregation)),
            ("weights", get_args(Weights)),
            ("time_clamp", get_args(TimeClamp)),
        ):
            if getattr(self, f) not in allowed:
                raise InvalidValue(f"convention {f} must be one of {', '.join(allowed)}, got {getattr(self, f)!r}")

    @property
    def name(self) -> str:
        """``cepb-2024`` for the default, otherwise ``cepb-2024+<changed options>``."""
        changed = [
            f"{f.name}={getattr(self, f.name)}"
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != f.default
        ]
        return "cepb-2024" if not changed else "cepb-2024+" + ",".join(changed)

    def as_dict(self) -> dict[str, str]:
        return {"name": self.name, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}


DEFAULT_CONVENTION = Convention()


@dataclass(frozen=True)
class Image:
    """The starting photo of a run, as the scene file records it."""

    id: int
    """The COCO image id (unique within a scene file)."""
    file_name: str
    width: int
    height: int


@dataclass(frozen=True)
class Instance:
    """One object in the box, as outlined on the starting photo."""

    uid: str
    """Stable id within its run (a COCO annotation id as text, or one the app makes)."""
    label: str
    """The name as written in the file; for the project's own files a catalog name."""
    outline: Outline = ()
    """Full (amodal) silhouette in photo pixels; ``()`` for a hidden object."""
    depth: int = 1
    """Depth rank: 1 = front-most (on top of the pile); ties occlude each other."""
    hidden: bool = False
    """Cannot be seen at all in the photo: occluded fraction 1, whatever the outline."""
    catalog_id: int | None = None
    """The Table I id this instance was matched to, or None when unmatched."""
    attributes: Mapping[str, Any] = field(default_factory=dict)
    """Other per-annotation attributes (CVAT's ``occluded``, ``rotation``, custom ones), kept."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "attributes", _frozen_mapping(self.attributes))
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1:
            raise InvalidValue(f"depth rank must be an integer >= 1, got {self.depth!r}")


@dataclass(frozen=True)
class Run:
    """One trial: the starting photo, its instances, and (once known) what the robot did."""

    image: Image
    instances: tuple[Instance, ...] = ()
    outcomes: Mapping[str, Outcome] | None = None
    """Per instance uid: ``placed``, a failure cause, or ``not_attempted``. ``None`` means
    the outcome has not been recorded (then no score is computed); uids missing from a
    recorded mapping count as ``not_attempted``."""
    elapsed_s: float | None = None
    """The whole task's elapsed time in seconds, for the timed score."""
    stage: Stage | None = None
    """The final phase test this trial belongs to (None: not recorded yet)."""
    subset: Subset | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Unknown per-image keys of the file, kept for a lossless round trip."""
    sequence: tuple[int, ...] | None = None
    """Stage 3 (Sequential): the predefined pick sequence, Table I ids in the order the
    objects are to be picked and placed; None when not recorded."""
    placed_order: tuple[str, ...] | None = None
    """Stage 3: the uids of the placed objects in the order they reached table B; the
    outcomes are checked against :attr:`sequence` with it. None when not recorded."""
    sequence_overrides: Mapping[str, str] = field(default_factory=dict)
    """Stage 3: uid -> why an object placed out of the sequence's order still counts as
    placed (the user's decision, kept with its reason)."""
    floor_corners: tuple[tuple[float, float], ...] | None = None
    """The clear box's inner floor as marked on the photo: its four corners (photo
    pixels, in the order marked); the assist's scale without a depth image. None: not marked."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "instances", tuple(self.instances))
        if self.outcomes is not None:
            object.__setattr__(self, "outcomes", _frozen_mapping(self.outcomes))
        object.__setattr__(self, "extra", _frozen_mapping(self.extra))
        if self.floor_corners is not None:
            corners = tuple((float(x), float(y)) for x, y in self.floor_corners)
            if len(corners) != 4 or not all(math.isfinite(v) for c in corners for v in c):
                raise InvalidValue(f"image {self.image.file_name!r}: the floor corners are four finite (x, y) points, "
                                   f"got {self.floor_corners!r}")
            object.__setattr__(self, "floor_corners", corners)
        object.__setattr__(self, "sequence_overrides", _frozen_mapping(self.sequence_overrides))
        if self.sequence is not None:
            object.__setattr__(self, "sequence", tuple(self.sequence))
        if self.placed_order is not None:
            object.__setattr__(self, "placed_order", tuple(self.placed_order))
        where = f"image {self.image.file_name!r}"
        uids = [i.uid for i in self.instances]
        if len(set(uids)) != len(uids):
            dup = sorted({u for u in uids if uids.count(u) > 1})
            raise InvalidValue(f"{where}: instance uids must be unique within a run, repeated: {', '.join(dup)}")
        if self.outcomes is not None:
            # A mistyped uid would silently turn the real object into "not attempted".
            unknown = sorted(set(self.outcomes) - set(uids))
            if unknown:
                raise InvalidValue(f"{where}: outcomes name objects that are not in the run: {', '.join(unknown)}")
            bad = sorted({str(v) for v in self.outcomes.values() if v not in OUTCOMES})
            if bad:
                raise InvalidValue(f"{where}: unknown outcome {', '.join(bad)}; use one of {', '.join(OUTCOMES)}")
        _check_seconds(where, "elapsed time", self.elapsed_s)
        if self.stage is not None and self.stage not in STAGES:
            raise InvalidValue(f"{where}: stage must be one of {', '.join(STAGES)}, got {self.stage!r}")
        _check_subset(where, self.subset)
        if self.sequence is not None:
            _check_object_ids(f"{where}: pick sequence", self.sequence)
        if self.placed_order is not None:
            unknown = sorted({u for u in self.placed_order if u not in uids})
            if unknown:
                raise InvalidValue(f"{where}: the placing order names objects that are not in the run: {', '.join(unknown)}")
            if len(set(self.placed_order)) != len(self.placed_order):
                dup = sorted({u for u in self.placed_order if self.placed_order.count(u) > 1})
                raise InvalidValue(f"{where}: the placing order names an object twice: {', '.join(dup)}")
        for uid, reason in self.sequence_overrides.items():
            if uid not in uids:
                raise InvalidValue(f"{where}: a sequence override names an object that is not in the run: {uid}")
            if not isinstance(reason, str) or not reason.strip():
                raise InvalidValue(f"{where}: the sequence override of object {uid} needs its reason")

    @property
    def phase(self) -> Stage | None:
        """The phase of the trial (a final phase test), or None when not recorded."""
        return self.stage

    def instance(self, uid: str) -> Instance:
        for inst in self.instances:
            if inst.uid == uid:
                return inst
        raise KeyError(uid)

    def outcome_of(self, uid: str) -> Outcome | None:
        """The recorded outcome of one instance (``not_attempted`` when missing), None if unrecorded."""
        if self.outcomes is None:
            return None
        return self.outcomes.get(uid, "not_attempted")


Box = tuple[float, float, float, float]
"""An axis-aligned box in photo pixels as COCO writes it: (x, y, width, height)."""


@dataclass(frozen=True)
class Prediction:
    """What the system under test reported for a Vision photo: a class and a box or a region.

    A region (a mask or polygon segmentation, as an exact outline: a mask becomes the
    outline of its pixels) makes it a *mask* prediction; with only a box it is a *box*
    prediction. The IoU with the labelled instance is computed, never stored
    (:mod:`cepb_annotate.core.vision`).
    """

    label: str
    """The class as the predictions file names it (a category name, or its id as text)."""
    catalog_id: int | None = None
    """The Table I object that class was matched to, None when it matches none."""
    score: float | None = None
    """The system's confidence, as written (not used to score)."""
    box: Box | None = None
    region: Outline = ()
    index: int | None = None
    """The prediction's position in the predictions file it came from (0 = the first)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "region", tuple(self.region))
        if self.box is not None:
            object.__setattr__(self, "box", tuple(float(v) for v in self.box))
            if len(self.box) != 4 or not all(math.isfinite(v) for v in self.box) or self.box[2] < 0 or self.box[3] < 0:
                raise InvalidValue(f"a prediction box is (x, y, width >= 0, height >= 0), got {self.box!r}")
        if self.box is None and not self.region:
            raise InvalidValue("a prediction needs a box or a region")
        if self.score is not None and (isinstance(self.score, bool) or not math.isfinite(self.score)):
            raise InvalidValue(f"a prediction score must be a finite number, got {self.score!r}")
        if self.index is not None and (isinstance(self.index, bool) or not isinstance(self.index, int) or self.index < 0):
            raise InvalidValue(f"a prediction index is a position >= 0, got {self.index!r}")

    @property
    def kind(self) -> Literal["mask", "box"]:
        return "mask" if self.region else "box"


@dataclass(frozen=True)
class VisionView:
    """One attempt of a Vision trial: one object alone in one configuration, photographed,
    labelled by hand, and what the system predicted on that photo. (Views of a photo that
    shows several labelled objects share its image; a scene file keeps one per photo.)"""

    image: Image
    instance: Instance | None = None
    """The labelled instance (its outline and catalog object); None until it is outlined."""
    configuration: str | None = None
    """The configuration (pose) shown, a name of the object's list in :class:`Configurations`."""
    prediction: Prediction | None = None
    """The system's prediction for this photo; None when it predicted nothing here."""
    time_s: float | None = None
    """The system's time for this photo in seconds, when measured."""
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Unknown per-image keys of the file, kept for a lossless round trip."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "extra", _frozen_mapping(self.extra))
        where = f"image {self.image.file_name!r}"
        _check_seconds(where, "the time", self.time_s)
        if self.configuration is not None and not isinstance(self.configuration, str):
            raise InvalidValue(f"{where}: a configuration is a name, got {self.configuration!r}")


@dataclass(frozen=True)
class VisionTrial:
    """A trial of Stage 1, phase 1 (Vision): every object of the subset alone in the middle
    of the large box, once per configuration (each a :class:`VisionView`)."""

    views: tuple[VisionView, ...] = ()
    subset: Subset | None = None
    elapsed_s: float | None = None
    """The whole trial's time in seconds; when None, the views' times add up to it (if all are given)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "views", tuple(self.views))
        _check_seconds("a Vision trial", "elapsed time", self.elapsed_s)
        _check_subset("a Vision trial", self.subset)
        photos: dict[int, Image] = {}
        for view in self.views:
            if photos.setdefault(view.image.id, view.image) != view.image:
                raise InvalidValue(f"a Vision trial has two different photos with image id {view.image.id}")

    @property
    def phase(self) -> Literal["vision"]:
        return "vision"


@dataclass(frozen=True)
class Attempt:
    """One pick-and-place attempt of a Picking or UnknownPicking trial."""

    catalog_id: int
    """The object tried (its Table I id)."""
    position: Position = "middle"
    configuration: str | None = None
    """The configuration (pose) it was placed in, a name of the object's list."""
    outcome: Outcome | None = None
    """``placed``, a failure cause, or ``not_attempted``; None until recorded."""
    time_s: float | None = None
    """The attempt's time in seconds, when measured."""
    note: str = ""

    def __post_init__(self) -> None:
        where = f"attempt at object {self.catalog_id!r}"
        if not _is_object_id(self.catalog_id):
            raise InvalidValue(f"{where}: the object is a Table I id (a whole number >= 1)")
        if self.position not in POSITIONS:
            raise InvalidValue(f"{where}: position must be one of {', '.join(POSITIONS)}, got {self.position!r}")
        if self.outcome is not None and self.outcome not in OUTCOMES:
            raise InvalidValue(f"{where}: unknown outcome {self.outcome!r}; use one of {', '.join(OUTCOMES)}")
        if self.configuration is not None and not isinstance(self.configuration, str):
            raise InvalidValue(f"{where}: a configuration is a name, got {self.configuration!r}")
        if not isinstance(self.note, str):
            raise InvalidValue(f"{where}: a note is text, got {self.note!r}")
        _check_seconds(where, "the time", self.time_s)


@dataclass(frozen=True)
class PickingTrial:
    """A trial of Stage 1, phase 2 (Picking) or Stage 2, phase 1 (UnknownPicking): each
    object in the five positions and its configurations, one :class:`Attempt` each."""

    phase: PickingPhase = "picking"
    attempts: tuple[Attempt, ...] = ()
    subset: Subset | None = None
    elapsed_s: float | None = None
    """The whole trial's time in seconds; when None, the attempts' times add up to it (if all are given)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "attempts", tuple(self.attempts))
        if self.phase not in PICKING_PHASES:
            raise InvalidValue(f"a picking trial's phase is one of {', '.join(PICKING_PHASES)}, got {self.phase!r}")
        _check_seconds(f"a {PHASE_NAME[self.phase]} trial", "elapsed time", self.elapsed_s)
        _check_subset(f"a {PHASE_NAME[self.phase]} trial", self.subset)


PhaseTrial = VisionTrial | PickingTrial
"""A trial of an intermediate phase."""


@dataclass(frozen=True)
class Configurations:
    """The configurations (poses) to test, per object: named by the user until the
    benchmark's list is imported (Fig. 2 gives examples, :data:`CONFIGURATION_EXAMPLES`)."""

    names: Mapping[int, tuple[str, ...]] = field(default_factory=dict)
    """Table I id -> the object's configuration names, in order."""
    imported_from: str | None = None
    """Where the list came from when it was imported; None when the user named them."""

    def __post_init__(self) -> None:
        names = {k: tuple(v) for k, v in dict(self.names).items()}
        object.__setattr__(self, "names", MappingProxyType(names))
        _check_object_ids("the configuration list", tuple(names))
        for object_id, values in names.items():
            if any(not isinstance(v, str) or not v.strip() for v in values):
                raise InvalidValue(f"the configurations of object {object_id} must be names (non-empty text)")
            if len(set(values)) != len(values):
                dup = sorted({v for v in values if values.count(v) > 1})
                raise InvalidValue(f"the configurations of object {object_id} name {', '.join(map(repr, dup))} twice")

    def of(self, object_id: int) -> tuple[str, ...]:
        """The configuration names of one object (``()`` when it has none yet)."""
        return self.names.get(object_id, ())


SUBMISSION_FIELDS: Mapping[str, str] = MappingProxyType(
    {
        "team": "team or lab name",
        "contact": "contact e-mail",
        "robot_model": "model of the robot (for a non-commercial one, its main features)",
        "robot_position": "position of the robot with respect to the working table",
        "gripper_type": "typology of the gripper",
        "vision_hardware": "vision system hardware (RGB, depth-only camera, ...)",
        "vision_software": "vision system software (point cloud, neural network, ...)",
        "camera_placement": "displacement of the vision system with respect to the manipulator",
        "grasping_strategy": "grasping strategy",
        "motion_planning": "motion planning algorithm",
        "grasp_synthesis": "grasp synthesis algorithm",
        "time_vision_s": "time spent for vision and decision-making, seconds (optional without time)",
        "time_planning_s": "time spent for planning, seconds (optional without time)",
        "time_execution_s": "time spent for execution, seconds (optional without time)",
        "time_overall_s": "overall time spent, seconds (optional without time)",
        "video": "the video of the entire test at normal speed: file name or link",
    }
)
"""The details the paper's section VIII asks for (the subset is per run), with their prompts."""

REQUIRED_SUBMISSION_FIELDS: tuple[str, ...] = (
    "robot_model",
    "robot_position",
    "gripper_type",
    "vision_hardware",
    "vision_software",
    "camera_placement",
    "grasping_strategy",
    "motion_planning",
    "grasp_synthesis",
    "video",
)
"""Details without which a submission is refused (unless drafted). Times are optional
for the category without time."""


@dataclass(frozen=True)
class SubmissionDetails:
    """What the benchmark website asks about the system, besides the runs themselves."""

    values: Mapping[str, Any] = field(default_factory=dict)
    """Keyed by :data:`SUBMISSION_FIELDS`; strings, or numbers for the ``time_*_s`` fields."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", _frozen_mapping(self.values))

    def get(self, key: str) -> Any:
        return self.values.get(key)

    def missing(self) -> tuple[str, ...]:
        """The required fields that are empty."""
        return tuple(k for k in REQUIRED_SUBMISSION_FIELDS if self.values.get(k) in (None, ""))


PHASE_DETAIL_FIELDS: tuple[str, ...] = ("video", "time_vision_s", "time_planning_s", "time_execution_s", "time_overall_s")
"""The details of section VIII that belong to one test (a phase's leaderboard entry has its
own video of the entire test and its own times); the others describe the system."""


@dataclass(frozen=True)
class PhaseTestDetails:
    """Per phase, the test's own :data:`PHASE_DETAIL_FIELDS`; a phase without one uses the
    system's value (:class:`SubmissionDetails`)."""

    values: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Phase (one of :data:`PHASES`) -> field -> a video (text) or a time (seconds >= 0).
    A phase with no field set is dropped."""

    def __post_init__(self) -> None:
        out: dict[str, Mapping[str, Any]] = {}
        for phase, fields in (self.values or {}).items():
            if phase not in PHASES:
                raise InvalidValue(f"a phase is one of {', '.join(PHASES)}, got {phase!r}")
            kept: dict[str, Any] = {}
            for key, value in fields.items():
                if key not in PHASE_DETAIL_FIELDS:
                    raise InvalidValue(f"a detail of one phase is one of {', '.join(PHASE_DETAIL_FIELDS)}, got {key!r}")
                if value is None:
                    continue
                if key == "video" and not (isinstance(value, str) and value.strip()):
                    raise InvalidValue(f"the video of {PHASE_NAME[phase]} is a file name or link (text), got {value!r}")
                if key != "video" and not is_seconds(value):
                    raise InvalidValue(f"{key} of {PHASE_NAME[phase]} is a number of seconds >= 0, got {value!r}")
                kept[key] = value
            if kept:
                out[phase] = _frozen_mapping(kept)
        object.__setattr__(self, "values", MappingProxyType({p: out[p] for p in PHASES if p in out}))

    def of(self, phase: str | None) -> Mapping[str, Any]:
        """The fields one phase sets itself (``{}`` for none, or for trials without a phase)."""
        return self.values.get(phase, {}) if phase is not None else {}

    def with_value(self, phase: str, key: str, value: Any) -> PhaseTestDetails:
        """A copy with one field of one phase set (None clears it: the system's value applies)."""
        values = {p: dict(v) for p, v in self.values.items()}
        values.setdefault(phase, {})[key] = value
        return PhaseTestDetails(values)


@dataclass(frozen=True)
class SceneFile:
    """The project's own file: one or more runs, the convention, the submission details."""

    runs: tuple[Run, ...] = ()
    """The trials of the final phase tests (Clutter, UnknownClutter, Sequential)."""
    convention: Convention = DEFAULT_CONVENTION
    details: SubmissionDetails = field(default_factory=SubmissionDetails)
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Unknown top-level keys (COCO ``info``, ``licenses``, ...), kept for a lossless round trip."""
    phase_trials: tuple[PhaseTrial, ...] = ()
    """The trials of the intermediate phases (Vision, Picking, UnknownPicking), in order."""
    configurations: Configurations = field(default_factory=Configurations)
    phase_details: PhaseTestDetails = field(default_factory=PhaseTestDetails)
    """Each phase's own video and times (``cepb.submission.phases`` in the file)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "runs", tuple(self.runs))
        object.__setattr__(self, "phase_trials", tuple(self.phase_trials))
        object.__setattr__(self, "extra", _frozen_mapping(self.extra))
        for trial in self.phase_trials:
            if not isinstance(trial, (VisionTrial, PickingTrial)):
                raise InvalidValue(f"a phase trial is a Vision or Picking trial, got {type(trial).__name__}")
        ids = [r.image.id for r in self.runs] + [i for t in self.vision_trials for i in dict.fromkeys(v.image.id for v in t.views)]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise InvalidValue(f"image ids must be unique within a scene file, repeated: {', '.join(map(str, dup))}")

    @property
    def vision_trials(self) -> tuple[VisionTrial, ...]:
        return tuple(t for t in self.phase_trials if isinstance(t, VisionTrial))

    @property
    def picking_trials(self) -> tuple[PickingTrial, ...]:
        return tuple(t for t in self.phase_trials if isinstance(t, PickingTrial))

# --- the small value rules, each written once --------------------------------------------


def is_seconds(value: object) -> bool:
    """Whether a value is a duration: a finite number of seconds >= 0 (a bool is not)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0


_UNIT_SECONDS = {
    **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), 3600.0),
    **dict.fromkeys(("m", "min", "mins", "minute", "minutes"), 60.0),
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), 1.0),
}
_AMOUNT = r"(?:\d+(?:\.\d*)?|\.\d+)"
_WITH_UNITS = re.compile(rf"(?:{_AMOUNT}\s*[a-z]+\s*)+")
_AMOUNT_UNIT = re.compile(rf"({_AMOUNT})\s*([a-z]+)")
_CLOCK = re.compile(r"(?:(\d+):)?(\d+):(\d\d(?:\.\d*)?)")
DURATION_FORMS = "95, 95 s, 1:35 or 1 min 35 s"
"""How a duration may be typed (said in the message refusing one)."""


def _typed_duration(text: str) -> float | None:
    """Seconds from a duration typed with units (``95 s``, ``1 min 35 s``, ``1m35s``, ``2 h``)
    or as a stopwatch shows it (``1:35``, ``1:02:03``); None when it is neither. Units
    come largest first, each once; a clock's seconds (and minutes after hours) are below 60."""
    t = text.strip().lower()
    clock = _CLOCK.fullmatch(t)
    if clock:
        hours, minutes, secs = clock.groups()
        if float(secs) >= 60 or (hours is not None and int(minutes) >= 60):
            return None
        return (int(hours or 0) * 60 + int(minutes)) * 60 + float(secs)
    if not _WITH_UNITS.fullmatch(t):
        return None
    total, last = 0.0, math.inf
    for amount, unit in _AMOUNT_UNIT.findall(t):
        scale = _UNIT_SECONDS.get(unit)
        if scale is None or scale >= last:
            return None
        total, last = total + float(amount) * scale, scale
    return total


def seconds(value: object, what: str, *, error: type[CepbError] = InvalidValue) -> float:
    """A duration as typed: a number, or text such as ``"12.5"``, ``"412 s"``, ``"1:35"``
    (a stopwatch's minutes and seconds) or ``"1 min 35 s"``: finite seconds >= 0, else ``error``."""
    if not isinstance(value, (str, SupportsFloat)):
        raise error(f"{what} is a number of seconds ({DURATION_FORMS}), got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        typed = _typed_duration(value) if isinstance(value, str) else None
        if typed is None:
            raise error(f"{what} is a number of seconds ({DURATION_FORMS}), got {value!r}") from None
        number = typed
    if not is_seconds(number):
        raise error(f"{what} is a number of seconds >= 0, got {value!r}")
    return number


def read_subset(value: object, *, error: type[CepbError] = InvalidValue) -> Subset | None:
    """A subset of Table II, 1-4 or ``"full"``, also as text (``"2"``, ``" Full "``); None stays None."""
    if value is None:
        return None
    read = value
    if isinstance(value, str):
        text = value.strip()
        read = int(text) if text.isascii() and text.isdigit() else text.lower()
    if read != "full" and not (isinstance(read, int) and not isinstance(read, bool) and read in SUBSETS):
        raise error(f"a subset is 1, 2, 3, 4 or full, got {value!r}")
    return cast(Subset, read)


def numeric_uid(uid: str) -> int | None:
    """The whole number a uid writes (``"12"`` -> 12); None for any other text (``"012"``, ``"a"``, ``"²"``)."""
    if not (uid.isascii() and uid.isdigit()):
        return None
    number = int(uid)
    return number if str(number) == uid else None


def max_numeric_uid(runs: Iterable[Run]) -> int:
    """The largest numeric uid of the trials (0 when there is none)."""
    return max((n for r in runs for i in r.instances if (n := numeric_uid(i.uid)) is not None), default=0)


def annotation_ids(runs: Iterable[Run]) -> dict[tuple[int, str], int]:
    """(image id, uid) -> the annotation id every file writes for an instance.

    A numeric uid is its own id, the first time it appears in the file; every other
    instance is numbered above the largest of those, in file order. Reading a written
    file back gives each instance its id as uid.
    """
    ids: dict[tuple[int, str], int] = {}
    used: set[int] = set()
    pending: list[tuple[int, str]] = []
    for run in runs:
        for inst in run.instances:
            key = (run.image.id, inst.uid)
            number = numeric_uid(inst.uid)
            if number is not None and number not in used:
                ids[key] = number
                used.add(number)
            else:
                pending.append(key)
    next_id = max(used, default=0) + 1
    for key in pending:
        ids[key] = next_id
        next_id += 1
    return ids


def filed_photos(scene_file: SceneFile) -> list[Run]:
    """Every photo of a scene file with its instances, in the order a file writes them: the
    runs, then each Vision photo (as a run holding its labelled instance)."""
    views = [Run(image=v.image, instances=(v.instance,) if v.instance else (), extra=v.extra)
             for t in scene_file.vision_trials for v in t.views]
    return [*scene_file.runs, *views]


def numbered_as_filed(scene_file: SceneFile) -> SceneFile:
    """The scene file with every uid replaced by its annotation id (:func:`annotation_ids`
    over :func:`filed_photos`), outcomes, placing orders and overrides included: the uids
    reading a written file gives."""
    ids = annotation_ids(filed_photos(scene_file))
    runs = []
    for run in scene_file.runs:
        uid = {inst.uid: str(ids[run.image.id, inst.uid]) for inst in run.instances}
        if all(new == old for old, new in uid.items()):
            runs.append(run)
            continue
        instances = tuple(dataclasses.replace(inst, uid=uid[inst.uid]) for inst in run.instances)
        outcomes = {uid[k]: v for k, v in run.outcomes.items()} if run.outcomes is not None else None
        placed = tuple(uid[k] for k in run.placed_order) if run.placed_order is not None else None
        overrides = {uid[k]: v for k, v in run.sequence_overrides.items()}
        runs.append(dataclasses.replace(run, instances=instances, outcomes=outcomes, placed_order=placed,
                                        sequence_overrides=overrides))
    trials: list[PhaseTrial] = []
    for trial in scene_file.phase_trials:
        if isinstance(trial, VisionTrial):
            views = tuple(
                v if v.instance is None or str(ids[v.image.id, v.instance.uid]) == v.instance.uid
                else dataclasses.replace(v, instance=dataclasses.replace(v.instance, uid=str(ids[v.image.id, v.instance.uid])))
                for v in trial.views
            )
            trial = dataclasses.replace(trial, views=views)
        trials.append(trial)
    return dataclasses.replace(scene_file, runs=tuple(runs), phase_trials=tuple(trials))
