"""The app's editing state: the session and its parts (the edit state with its undo
history, the photos, the live numbers), the session file, autosave, and the lock the app
and the autosave share (first come, first served). Knows nothing of viser or of the browser.

May import: :mod:`cepb_annotate.core`, :mod:`cepb_annotate.formats`.
"""
