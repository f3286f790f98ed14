"""Scene nodes of the browser app: the photo, object fills/outlines/labels, handles, the draft.

:class:`SceneDrawer` keeps one set of viser nodes per object and, on every redraw,
updates only the properties that changed (a vertex drag changes the dragged outline and
the colours and labels of the objects it overlaps, nothing else). The numbers and
arrays come from :func:`cepb_annotate.view.scene_drawing`; this module only places them
in the world (:class:`~cepb_annotate.app_canvas.PhotoFrame`) and stacks fills by depth.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from cepb_annotate.app_canvas import PHOTO_WXYZ, WORLD_LONG_SIDE, PhotoFrame, disk_mesh, display_pixels
from cepb_annotate.errors import CepbError
from cepb_annotate.io_image import read_photo
from cepb_annotate.view import HANDLE_COLOR, HANDLE_SELECTED

Z_FILL, Z_STEP = 0.0005, 0.0002
"""Fills stack by node height, the front-most highest. Tiny, so nothing shows parallax."""
Z_TOP = 0.01
"""Height of the handles and the draft, above every fill."""
HANDLE_RADIUS = 0.0045 * WORLD_LONG_SIDE
"""Vertex handle size in world units (the photo's long side is WORLD_LONG_SIDE)."""
PLACEHOLDER_GREY = 200


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    return a == b


class SceneDrawer:
    """Owns every scene node the app draws (all on the shared ``server.scene``)."""

    def __init__(self, server: Any, on_drag: Callable[[Any], Any]) -> None:
        self.server = server
        self.frame = PhotoFrame(1, 1)
        self.photo_problem: str | None = None
        """Why the photo could not be shown (None when it is shown)."""
        self._on_drag = on_drag
        self._photo_key: Any = None
        self._nodes: dict[str, dict[str, Any]] = {}
        self._drawn: dict[str, Any] = {}
        self._handles: Any = None
        self._handles_key: Any = None
        self.handle_owner: str | None = None
        self.handle_map: tuple[tuple[int, int, int], ...] = ()
        """(part, ring, index) of each vertex handle (a dragged handle's ``instance_index``)."""
        self._draft: dict[str, Any] = {}
        disk = disk_mesh(HANDLE_RADIUS)
        self._disk = disk
        self._small_disk = disk_mesh(HANDLE_RADIUS * 0.7)

    # --- the photo ----------------------------------------------------------------------

    def photo(self, image: Any, data: bytes | None) -> bool:
        """Show a trial's photo (grey when missing); True when the frame changed."""
        key = None if image is None else (image.id, image.width, image.height, id(data))
        if key == self._photo_key:
            return False
        self._photo_key = key
        before = self.frame
        self.photo_problem = None
        if image is None:
            self.frame = PhotoFrame(4, 3)
            pixels = np.full((3, 4, 3), PLACEHOLDER_GREY, np.uint8)
        else:
            self.frame = PhotoFrame(image.width, image.height)
            pixels = None
            if data is not None:
                try:
                    pixels = read_photo(data, name=image.file_name).pixels
                except CepbError as e:
                    self.photo_problem = str(e)
            else:
                self.photo_problem = "missing"
            if pixels is None:
                # A grey stand-in of the right proportions keeps the outlines editable.
                side = 512 / max(image.width, image.height)
                pixels = np.full((max(1, round(image.height * side)), max(1, round(image.width * side)), 3),
                                 PLACEHOLDER_GREY, np.uint8)
        f = self.frame
        self.server.scene.add_image(
            "/photo", display_pixels(pixels), render_width=f.width / f.scale, render_height=f.height / f.scale,
            format="jpeg", jpeg_quality=88, wxyz=PHOTO_WXYZ, cast_shadow=False, receive_shadow=False)
        for uid in list(self._nodes):
            self._remove(uid)
        self._clear_handles()
        return self.frame != before

    # --- objects ------------------------------------------------------------------------

    def _remove(self, uid: str) -> None:
        for handle in self._nodes.pop(uid, {}).values():
            handle.remove()
        self._drawn.pop(uid, None)

    def objects(self, instances: Any) -> None:
        """Draw every :class:`~cepb_annotate.view.InstanceDrawing` (back to front)."""
        present = {d.uid for d in instances}
        for uid in set(self._nodes) - present:
            self._remove(uid)
        for d in instances:
            old = self._drawn.get(d.uid)
            if old is None or old != d:
                self._object(d, old)
                self._drawn[d.uid] = d

    def _object(self, d: Any, old: Any) -> None:
        """Create or update one object's fill, outline and label, touching only what changed."""
        scene, f = self.server.scene, self.frame
        base = f"/objects/{d.uid}"
        z = Z_FILL + Z_STEP * d.stack
        nodes = self._nodes.setdefault(d.uid, {})

        def changed(*names: str) -> bool:
            return old is None or any(not _same(getattr(old, n), getattr(d, n)) for n in names)

        if changed("fill_vertices", "fill_faces") or "fill" not in nodes:
            if "fill" in nodes:
                nodes.pop("fill").remove()
            if len(d.fill_faces):
                nodes["fill"] = scene.add_mesh_simple(
                    f"{base}/fill", f.to_world(d.fill_vertices).astype(np.float32), np.asarray(d.fill_faces),
                    color=d.color, opacity=d.opacity, side="double",
                    cast_shadow=False, receive_shadow=False, position=(0.0, 0.0, z))
        else:
            fill = nodes["fill"]
            if changed("color"):
                fill.color = d.color
            if changed("opacity"):
                fill.opacity = d.opacity
            if changed("stack"):
                fill.position = (0.0, 0.0, z)
        points = f.to_world(np.asarray(d.segments).reshape(-1, 2)).reshape(-1, 2, 3)
        line = nodes.get("outline")
        if line is None or changed("line_width") or len(points) == 0:
            if line is not None:
                nodes.pop("outline").remove()
            if len(points):
                nodes["outline"] = scene.add_line_segments(
                    f"{base}/outline", points, colors=d.outline_color, thickness=d.line_width,
                    thickness_units="screen", position=(0.0, 0.0, z + Z_STEP / 2))
        else:
            if changed("segments", "outline_color"):
                line.points = points
                line.colors = np.tile(np.array(d.outline_color, np.uint8), (len(points), 2, 1))
            if changed("stack"):
                line.position = (0.0, 0.0, z + Z_STEP / 2)
        at = tuple(f.to_world([d.label_at], Z_TOP)[0])
        label = nodes.get("label")
        if label is None:
            nodes["label"] = scene.add_label(f"{base}/label", d.label, position=at, anchor="center-center",
                                             font_screen_scale=0.85)
        else:
            if changed("label"):
                label.text = d.label
            if changed("label_at"):
                label.position = at

    # --- vertex handles of the selected object --------------------------------------------

    def _clear_handles(self) -> None:
        if self._handles is not None:
            self._handles.remove()
        self._handles, self._handles_key, self.handle_owner, self.handle_map = None, None, None, ()

    def handles(self, handles: Any, active: tuple[int, int, int] | None) -> None:
        """The selected object's :class:`~cepb_annotate.view.VertexHandles`; the active one
        (last clicked or dragged, what Delete removes) in another colour."""
        if handles is None or not handles.points:
            self._clear_handles()
            return
        key = (handles, active)
        if self._handles_key is not None and self._handles_key[0] == handles and self._handles_key[1] == active:
            return
        keys = tuple(handles.where)
        positions = self.frame.to_world(handles.points, Z_TOP)
        colors = np.array([HANDLE_SELECTED if k == active else HANDLE_COLOR for k in keys], np.uint8)
        if self._handles is not None and self.handle_owner == handles.uid and self.handle_map == keys:
            self._handles.batched_positions = positions
            self._handles.batched_colors = colors
        else:
            if self._handles is not None:
                self._handles.remove()
            vertices, faces = self._disk
            self._handles = self.server.scene.add_batched_meshes_simple(
                "/handles", vertices, faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(keys), 1)),
                batched_positions=positions, batched_colors=colors, lod="off", material="toon3",
                cast_shadow=False, receive_shadow=False)
            self._handles.on_drag(self._on_drag)
        self._handles_key, self.handle_owner, self.handle_map = key, handles.uid, keys

    # --- the outline being drawn ------------------------------------------------------------

    def draft(self, draft: Any) -> None:
        """The open polyline in magenta, the edge closing would add dimmer, the points as dots."""
        for handle in self._draft.values():
            handle.remove()
        self._draft = {}
        if draft is None or len(draft.points) == 0:
            return
        scene, f = self.server.scene, self.frame
        if len(draft.segments):
            seg = f.to_world(np.asarray(draft.segments).reshape(-1, 2), Z_TOP).reshape(-1, 2, 3)
            self._draft["line"] = scene.add_line_segments("/draft/line", seg, colors=draft.color, thickness=3.0,
                                                          thickness_units="screen")
        if draft.closing is not None:
            seg = f.to_world(np.asarray(draft.closing).reshape(-1, 2), Z_TOP).reshape(-1, 2, 3)
            self._draft["closing"] = scene.add_line_segments(
                "/draft/closing", seg, colors=(255, 170, 255), thickness=1.5, thickness_units="screen")
        pts = f.to_world(draft.points, Z_TOP * 1.5)
        colors = np.array([HANDLE_SELECTED] + [draft.color] * (len(pts) - 1), np.uint8)
        vertices, faces = self._small_disk
        self._draft["points"] = scene.add_batched_meshes_simple(
            "/draft/points", vertices, faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(pts), 1)),
            batched_positions=pts, batched_colors=colors, lod="off", material="toon3",
            cast_shadow=False, receive_shadow=False)
