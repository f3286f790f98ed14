"""The browser app: the thin viser shell that turns browser events into session calls and
draws what :mod:`cepb_annotate.view` computes. The only subpackage that imports viser.

May import: every subpackage below it (core, formats, submission, session, view, assist, and synth
for the looks the object chooser draws its pictures in) and viser.
"""
