"""A Vision photo edited as a trial: its labelled instances as a :class:`~cepb_annotate.core.model.Run`,
and that run written back into its :class:`~cepb_annotate.core.model.VisionTrial`.

The app outlines a Vision photo with the same tools as a clutter photo, which edit a
``Run``. :func:`photo_run` gives the photo's labelled instances as one (the trial's
subset, no outcomes); :func:`with_photo_run` puts an edited run back:

* an instance keeps its view (configuration, prediction, time), matched by uid;
* a view whose instance is no longer in the run keeps its configuration and prediction,
  unlabelled (deleting the outline does not delete the configuration);
* a new instance labels the first unlabelled view of the photo; when every view of the
  photo is labelled, a new instance is refused (one labelled instance per configuration).

>>> from cepb_annotate.core.model import Image, Instance, VisionTrial, VisionView
>>> photo = Image(7, "mug_upright.jpg", 640, 448)
>>> trial = VisionTrial((VisionView(photo, configuration="upright"),), subset=1)
>>> square = ((((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)),),)
>>> run = photo_run(trial, 7)
>>> edited = dataclasses.replace(run, instances=(Instance("1", "Mug", square, catalog_id=10),))
>>> with_photo_run(trial, edited).views[0].instance.label, with_photo_run(trial, edited).views[0].configuration
('Mug', 'upright')
"""

from __future__ import annotations

import dataclasses

from cepb_annotate.core.editing import EditError
from cepb_annotate.core.model import PhaseTrial, Run, SceneFile, VisionTrial


def vision_trial_of(scene_file: SceneFile, image_id: int) -> int | None:
    """The index in ``scene_file.phase_trials`` of the Vision trial holding this photo (None: none does)."""
    for k, trial in enumerate(scene_file.phase_trials):
        if isinstance(trial, VisionTrial) and any(v.image.id == image_id for v in trial.views):
            return k
    return None


def photo_ids(trial: VisionTrial) -> tuple[int, ...]:
    """The trial's photos (image ids), in the order of their first view."""
    return tuple(dict.fromkeys(v.image.id for v in trial.views))


def photo_run(trial: VisionTrial, image_id: int) -> Run:
    """The photo's labelled instances as a run (KeyError when the trial has no such photo)."""
    views = [v for v in trial.views if v.image.id == image_id]
    if not views:
        raise KeyError(image_id)
    return Run(image=views[0].image, instances=tuple(v.instance for v in views if v.instance is not None),
               subset=trial.subset, extra=views[0].extra)


def with_photo_run(trial: VisionTrial, run: Run) -> VisionTrial:
    """The trial with one photo's instances as in ``run`` (see the module docstring); an
    :class:`~cepb_annotate.core.editing.EditError` when the run holds more instances than the
    photo has configurations."""
    views = list(trial.views)
    here = [k for k, v in enumerate(views) if v.image.id == run.image.id]
    if not here:
        raise KeyError(run.image.id)
    by_uid = {i.uid: i for i in run.instances}
    placed: set[str] = set()
    for k in here:
        inst = views[k].instance
        if inst is None:
            continue
        now = by_uid.get(inst.uid)
        if now is not None and inst.uid not in placed:
            placed.add(inst.uid)
            if now is not inst:
                views[k] = dataclasses.replace(views[k], instance=now)
        else:
            views[k] = dataclasses.replace(views[k], instance=None)
    new = [i for i in run.instances if i.uid not in placed]
    for k in here:
        if new and views[k].instance is None:
            views[k] = dataclasses.replace(views[k], instance=new.pop(0))
    if new:
        labelled = len(here)
        raise EditError(
            f"{run.image.file_name} is a Vision photo with {labelled} configuration{'s' if labelled > 1 else ''}, "
            f"each labelled already (one outline per configuration): edit its outline, or delete it first")
    return dataclasses.replace(trial, views=tuple(views))


def with_trial_fields(now: VisionTrial, then: VisionTrial) -> VisionTrial:
    """What undoing or redoing an edit of a Vision trial's own fields puts back: ``then``'s
    subset, time and photos (a photo added or taken away comes or goes), each photo with
    ``then``'s configuration, prediction and time, and ``now``'s labelled instance (the
    outlines have their photos' own undo)."""
    views = []
    for k, old in enumerate(then.views):
        cur = now.views[k] if k < len(now.views) else None
        if cur is not None and cur.image.id == old.image.id:
            views.append(dataclasses.replace(cur, configuration=old.configuration, prediction=old.prediction,
                                             time_s=old.time_s))
        else:
            views.append(old)
    return dataclasses.replace(now, views=tuple(views), subset=then.subset, elapsed_s=then.elapsed_s)


def replaced_trial(trials: tuple[PhaseTrial, ...], index: int, trial: PhaseTrial) -> tuple[PhaseTrial, ...]:
    """The phase trials with the one at ``index`` replaced."""
    return (*trials[:index], trial, *trials[index + 1:])
