"""The assist: one click on an object to its whole (amodal) outline, without model weights.

Pure: arrays in, outlines out, no file access. :mod:`~cepb_annotate.assist.camera` holds
the pinhole intrinsics and the projection of the shape table's poses,
:mod:`~cepb_annotate.assist.segment` finds the visible region seeded by the clicks
(GrabCut on colour, depth discontinuities as the strongest edge cue),
:mod:`~cepb_annotate.assist.fit` fits the catalog object's silhouettes to it, and
:mod:`~cepb_annotate.assist.propose` puts them together into a :class:`Proposal`
(``docs/assist.md``); :mod:`~cepb_annotate.assist.workers` runs a proposal's independent
pieces of work on a second thread (the same results, sooner on two cores).

A subpackage of its own rather than a part of the core because it needs OpenCV
(GrabCut, template matching, contours), which the core never loads.

May import: :mod:`cepb_annotate.core`, numpy, shapely, OpenCV. Never the formats, the
session, the app or the commands.
"""
