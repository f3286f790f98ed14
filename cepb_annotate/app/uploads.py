"""The upload size limit, applied while the upload arrives.

viser assembles an upload in memory from its parts and only then calls the upload
button's callback, so a limit checked there holds the whole file first (a 230 MB upload
once took 94 s and 554 MB of server memory before it was refused). :class:`UploadLimit`
watches the transfer itself: an upload whose *declared* size passes the limit is dropped
on its first message, and one whose *received* bytes pass it (a client that lies about
the size) as soon as they do. Dropping forgets the parts received so far; later parts of
that transfer are ignored by viser, and the tab is told why.

This reads viser's upload bookkeeping (``_current_file_upload_states``) and registers on
its message handlers: both are internals of the pinned viser version, checked by
:meth:`UploadLimit.attach`, which refuses to start on a viser that lacks them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser
from viser import _messages

Refused = Callable[[viser.ClientHandle | None, str, int], None]
"""Told (tab, file name, bytes declared or received) when an upload is dropped."""


class UploadLimit:
    """Drops uploads larger than :attr:`limit` bytes while they arrive (see the module docstring)."""

    def __init__(self, server: viser.ViserServer, limit: int, refused: Refused) -> None:
        self.server = server
        self.limit = limit
        """Bytes; may be changed while the server runs."""
        self.refused = refused
        self.dropped = 0
        """How many uploads were dropped (for tests and benchmarks)."""

    def attach(self) -> UploadLimit:
        gui: Any = self.server.gui
        states = getattr(gui, "_current_file_upload_states", None)
        interface = getattr(gui, "_websock_interface", None)
        if not isinstance(states, dict) or interface is None:
            raise RuntimeError("this viser version keeps uploads differently; the upload limit cannot be applied")
        # Registered after viser's own handlers, so these run once viser has booked the message.
        interface.register_handler(_messages.FileTransferStartUpload, self._started)
        interface.register_handler(_messages.FileTransferPart, self._part)
        return self

    def _states(self) -> dict[str, dict[str, Any]]:
        gui: Any = self.server.gui
        states: dict[str, dict[str, Any]] = gui._current_file_upload_states
        return states

    def _started(self, client_id: int, message: _messages.FileTransferStartUpload) -> None:
        if message.size_bytes > self.limit:
            self._drop(client_id, message.transfer_uuid, message.filename, message.size_bytes)

    def _part(self, client_id: int, message: _messages.FileTransferPart) -> None:
        state = self._states().get(message.transfer_uuid)
        if state is not None and int(state["transferred_bytes"]) > self.limit:
            self._drop(client_id, message.transfer_uuid, str(state["filename"]), int(state["transferred_bytes"]))

    def _drop(self, client_id: int, transfer_uuid: str, name: str, size: int) -> None:
        if self._states().pop(transfer_uuid, None) is None:
            return
        self.dropped += 1
        self.refused(self.server.get_clients().get(client_id), name, size)
