"""Scene nodes of the browser app: the photo, object fills/outlines/labels, handles, the draft.

:class:`SceneDrawer` draws what every tab shares on ``server.scene`` (the photo, the
fills, the outlines, the labels, the box floor marked on the trial); :class:`TabDrawer`
draws what is one tab's own on its ``client.scene`` (its selected outline, white and
wider, over the shared one; its vertex handles; the outline it is drawing; the selected
object's label when the shared layout left it out; the assist's proposal it shows and
the floor corners it is marking). :class:`SceneDrawer` keeps one set of viser nodes per object and, on every redraw,
updates only the properties that changed (a vertex drag changes the dragged outline and
the colours and labels of the objects it overlaps, nothing else). The numbers and
arrays come from :func:`cepb_annotate.view.scene.scene_drawing`; this module only places them
in the world (:class:`~cepb_annotate.app.canvas.PhotoFrame`) and stacks fills by depth.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine, Mapping, Sequence
from typing import Any

import functools

import cv2

import numpy as np
import viser

from cepb_annotate.app.canvas import PHOTO_WXYZ, WORLD_LONG_SIDE, PhotoFrame, Redrawn, disk_mesh, display_pixels
from cepb_annotate.core.colors import hatch_mask
from cepb_annotate.view.labels import layout_labels
from cepb_annotate.core.errors import CepbError
from cepb_annotate.formats.images import read_photo
from cepb_annotate.core.model import Image, Outline
from cepb_annotate.view.scene import (
    HANDLE_COLOR,
    HANDLE_SELECTED,
    LINE_WIDTH,
    SELECTED_LINE_WIDTH,
    SELECTED_OUTLINE,
    DraftDrawing,
    InstanceDrawing,
    VertexHandles,
)

DragHandler = Callable[[viser.SceneNodeDragEvent[viser.BatchedMeshHandle]], Coroutine[Any, Any, None]]
"""What a vertex handle drag calls (asynchronously: drag phases then arrive in order)."""

Z_FILL, Z_STEP = 0.003, 0.001
"""Heights above the photo of the fills, then the outlines: far enough apart for the depth
buffer at the camera's near plane (0.05), small enough to show no parallax (< 1 px)."""
FILL_PICTURE_SIDE = 2048
"""The fill picture's long side at most (the GPU scales it up to the photo's size)."""
Z_TOP = 0.01
"""Height of the handles and the draft, above every fill."""
HANDLE_RADIUS = 0.0045 * WORLD_LONG_SIDE
"""Vertex handle size in world units (the photo's long side is WORLD_LONG_SIDE)."""
PLACEHOLDER_GREY = 200
PROPOSAL_COLOR = (255, 140, 0)
"""The edge of the assist's proposal on show (thick, orange, over everything)."""
FLOOR_COLOR = (0, 200, 230)
"""The box's floor: a cyan quadrilateral with a cross at each corner."""
CLICK_COLOR, NEGATIVE_COLOR, MARK_EDGE = (86, 180, 233), (225, 25, 60), (20, 20, 20)
"""The assist's clicks on show: a sky-blue plus where the object is, a crimson cross where
it is not (two shapes as well as two colours: told apart without colour vision), each
over a wider dark stroke that keeps it seen on any object."""
Z_PROPOSAL, Z_FLOOR, Z_CLICKS = 0.02, 0.015, 0.025
PHOTO_CACHE = 4
"""Decoded photos kept for switching between trials."""


class SceneDrawer:
    """Owns every scene node the app draws (all on the shared ``server.scene``)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.frame = PhotoFrame(1, 1)
        self.photo_problem: str | None = None
        """Why the photo could not be shown (None when it is shown)."""
        self._photo_key: tuple[int, int, int, int] | None = None
        self._photo_cache: dict[int, tuple[bytes | None, tuple[int, int], np.ndarray, str | None]] = {}
        """image id -> (the bytes, the recorded size, pixels as shown, problem): the bytes are
        kept so that a cached entry is only used for the very same photo."""
        self._fills: viser.ImageHandle | None = None
        self._fills_key: object = None
        self._outlines: dict[str, viser.LineSegmentsHandle] = {}
        self._outline_state: dict[str, object] = {}
        self._labels: dict[str, viser.LabelHandle] = {}
        self._label_state: dict[str, tuple[str, tuple[float, float], bool]] = {}
        self._floor: Redrawn[viser.LineSegmentsHandle] = Redrawn()

    def _forget_objects(self) -> None:
        """Remove every object node (a new photo: the world size may have changed)."""
        for node in (self._fills, *self._outlines.values(), *self._labels.values()):
            if node is not None:
                node.remove()
        self._fills, self._fills_key = None, None
        self._outlines, self._outline_state, self._labels, self._label_state = {}, {}, {}, {}

    # --- the photo ----------------------------------------------------------------------

    def photo(self, image: Image | None, data: bytes | None) -> bool:
        """Show a trial's photo (grey when missing or unreadable); True when the frame changed."""
        key = None if image is None else (image.id, image.width, image.height, id(data))
        if key == self._photo_key:
            return False
        self._photo_key = key
        before = self.frame
        if image is None:
            self.frame = PhotoFrame(4, 3)
            pixels, self.photo_problem = np.full((3, 4, 3), PLACEHOLDER_GREY, np.uint8), None
        else:
            self.frame = PhotoFrame(image.width, image.height)
            pixels, self.photo_problem = self._decoded(image, data)
        f = self.frame
        self.server.scene.add_image(
            "/photo", pixels, render_width=f.width / f.scale, render_height=f.height / f.scale,
            format="jpeg", jpeg_quality=88, wxyz=PHOTO_WXYZ, cast_shadow=False, receive_shadow=False)
        self._forget_objects()
        return self.frame != before

    def _decoded(self, image: Image, data: bytes | None) -> tuple[np.ndarray, str | None]:
        """The photo as shown (downscaled), and what is wrong with it; the last few are kept
        so that switching between trials does not decode a 12-megapixel photo every time."""
        cached = self._photo_cache.get(image.id)
        if cached is not None and cached[0] is data and cached[1] == (image.width, image.height):
            return cached[2], cached[3]
        pixels, problem = None, None
        if data is None:
            problem = "missing"
        else:
            try:
                decoded = read_photo(data, name=image.file_name).pixels
                if decoded.shape[:2] != (image.height, image.width):
                    problem = (f"the photo is {decoded.shape[1]} x {decoded.shape[0]} px but the trial records "
                               f"{image.width} x {image.height}: outlines may not sit on it")
                pixels = display_pixels(decoded)
            except CepbError as e:
                problem = str(e)
        if pixels is None:
            # A grey stand-in of the right proportions keeps the outlines editable.
            side = 512 / max(image.width, image.height)
            pixels = np.full((max(1, round(image.height * side)), max(1, round(image.width * side)), 3),
                             PLACEHOLDER_GREY, np.uint8)
        self._photo_cache[image.id] = (data, (image.width, image.height), pixels, problem)
        while len(self._photo_cache) > PHOTO_CACHE:
            self._photo_cache.pop(next(iter(self._photo_cache)))
        return pixels, problem

    # --- objects ------------------------------------------------------------------------

    def objects(self, instances: Sequence[InstanceDrawing], outlines: Mapping[str, Outline], *,
                dragging: bool = False) -> None:
        """Draw every :class:`~cepb_annotate.view.scene.InstanceDrawing` (given back to front).

        The fills are one RGBA picture painted back to front: a single textured plane
        renders fast everywhere, where forty overlapping transparent meshes brought
        software WebGL down to a frame or two per second. Outlines are one line node
        (the selected one a second, wider node); labels sit on what shows of each object,
        left out where they would overlap one in front (:mod:`cepb_annotate.view.labels`).
        While a vertex is dragged only the outlines follow: redrawing the fills and the
        labels at every step kept a software-rendered browser too busy to show the
        numbers; they catch up when the drag ends.
        """
        instances = tuple(instances)
        if dragging:
            self._draw_outlines(instances)
            return
        fills_key = tuple((d.uid, outlines.get(d.uid), d.color, d.opacity) for d in instances)
        if fills_key != self._fills_key:
            self._fills_key = fills_key
            self._draw_fills(instances, outlines)
        self._draw_outlines(instances)
        present = {d.uid for d in instances}
        for uid in set(self._labels) - present:
            self._labels.pop(uid).remove()
            self._label_state.pop(uid, None)
        f = self.frame
        for placed in layout_labels(instances, outlines, max(f.width, f.height)):
            state = (placed.text, placed.at, placed.shown)
            if self._label_state.get(placed.uid) == state:
                continue
            at = tuple(f.to_world([placed.at], Z_TOP)[0])
            label = self._labels.get(placed.uid)
            if label is None:
                self._labels[placed.uid] = self.server.scene.add_label(
                    f"/labels/{placed.uid}", placed.text, position=at, anchor="center-center",
                    font_screen_scale=0.85, visible=placed.shown)
            else:
                label.text, label.position, label.visible = placed.text, at, placed.shown
            self._label_state[placed.uid] = state

    def floor(self, corners: Sequence[tuple[float, float]] | None) -> None:
        """The box floor marked on the trial (a cyan quadrilateral; None: not marked)."""
        f = self.frame
        key = None if not corners else (tuple(corners), f)

        def make() -> viser.LineSegmentsHandle:
            return self.server.scene.add_line_segments(
                "/floor", floor_segments(f, corners or (), closed=True), colors=FLOOR_COLOR, thickness=3.0,
                thickness_units="screen")

        self._floor.show(key, make)

    def label_of(self, uid: str) -> tuple[str, tuple[float, float], bool] | None:
        """(text, photo pixel, shown) of an object's shared label as last placed."""
        return self._label_state.get(uid)

    def _draw_fills(self, instances: Sequence[InstanceDrawing], outlines: Mapping[str, Outline]) -> None:
        f = self.frame
        rgba = fill_picture(instances, outlines, f.width, f.height)
        if self._fills is None:
            self._fills = self.server.scene.add_image(
                "/fills", rgba, render_width=f.width / f.scale, render_height=f.height / f.scale, format="png",
                wxyz=PHOTO_WXYZ, position=(0.0, 0.0, Z_FILL), cast_shadow=False, receive_shadow=False)
        else:
            self._fills.image = rgba

    def _draw_outlines(self, instances: Sequence[InstanceDrawing], only: str | None = None) -> None:
        f = self.frame
        rest = [d for d in instances if not d.selected and len(d.segments)]
        chosen = [d for d in instances if d.selected and len(d.segments)]
        for key, group, width in (("all", rest, LINE_WIDTH), ("selected", chosen, SELECTED_LINE_WIDTH)):
            if only is not None and key != only:
                continue
            state = tuple((d.uid, d.segments.tobytes(), d.outline_color) for d in group)
            if self._outline_state.get(key) == state:
                continue
            self._outline_state[key] = state
            node = self._outlines.pop(key, None)
            if not group:
                if node is not None:
                    node.remove()
                continue
            points = f.to_world(np.concatenate([np.asarray(d.segments) for d in group]).reshape(-1, 2))
            points = points.reshape(-1, 2, 3)
            colors = np.concatenate([np.tile(np.array(d.outline_color, np.uint8), (len(d.segments), 2, 1))
                                     for d in group])
            z = Z_FILL + (2 if key == "selected" else 1) * Z_STEP
            if node is not None and len(node.points) == len(points):
                node.points, node.colors = points, colors
                self._outlines[key] = node
            else:
                if node is not None:
                    node.remove()
                self._outlines[key] = self.server.scene.add_line_segments(
                    f"/outlines/{key}", points, colors=colors, thickness=width, thickness_units="screen",
                    position=(0.0, 0.0, z))


class TabDrawer:
    """The scene nodes of one tab (on its ``client.scene``; see the module docstring)."""

    def __init__(self, scene: viser.SceneApi, shared: SceneDrawer, on_drag: DragHandler) -> None:
        self.scene = scene
        self.shared = shared
        self._on_drag = on_drag
        self._selected: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._label: Redrawn[viser.LabelHandle] = Redrawn()
        self._handles: viser.BatchedMeshHandle | None = None
        self._handles_key: object = None
        self.handle_owner: str | None = None
        self.handle_map: tuple[tuple[int, int, int], ...] = ()
        """(part, ring, index) of each vertex handle (a dragged handle's ``instance_index``)."""
        self._draft_line: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._draft_closing: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._draft_points: Redrawn[viser.BatchedMeshHandle] = Redrawn()
        self._proposal: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._clicks: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._clicks_edge: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._floor: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._disk = disk_mesh(HANDLE_RADIUS)
        self._small_disk = disk_mesh(HANDLE_RADIUS * 0.7)

    # --- the assist: the proposal on show, the floor being marked ------------------------

    def proposal(self, outline: Outline | None) -> None:
        """The edge of the assist's proposal this tab shows, thick and orange (None: none)."""
        f = self.shared.frame
        key = None if not outline else (outline, f)

        def make() -> viser.LineSegmentsHandle:
            segs = [np.stack([pts, np.roll(pts, -1, axis=0)], axis=1)
                    for part in outline or () for ring in part for pts in [np.asarray(ring, float)]]
            world = f.to_world(np.concatenate(segs).reshape(-1, 2), Z_PROPOSAL).reshape(-1, 2, 3)
            return self.scene.add_line_segments("/tab/proposal", world, colors=PROPOSAL_COLOR, thickness=5.0,
                                                thickness_units="screen")

        self._proposal.show(key, make)

    def assist_clicks(self, clicks: Sequence[tuple[float, float]], negatives: Sequence[tuple[float, float]]) -> None:
        """Where this tab clicked for the proposal on show: a plus at each click on the
        object, a cross at each shift-click off it (none: nothing)."""
        f = self.shared.frame
        key = None if not clicks and not negatives else (tuple(clicks), tuple(negatives), f)

        def make(edge: bool) -> Callable[[], viser.LineSegmentsHandle]:
            def made() -> viser.LineSegmentsHandle:
                segs, colors = click_marks(f, clicks, negatives, edge=edge)
                return self.scene.add_line_segments("/tab/clicks_edge" if edge else "/tab/clicks", segs, colors=colors,
                                                    thickness=8.0 if edge else 3.5, thickness_units="screen")
            return made

        self._clicks_edge.show(key, make(True))
        self._clicks.show(key, make(False))

    def floor_marking(self, corners: Sequence[tuple[float, float]] | None) -> None:
        """The floor corners this tab has marked so far, joined in order (None or none: nothing)."""
        f = self.shared.frame
        key = None if not corners else (tuple(corners), f)

        def make() -> viser.LineSegmentsHandle:
            return self.scene.add_line_segments(
                "/tab/floor", floor_segments(f, corners or (), closed=False), colors=FLOOR_COLOR, thickness=3.0,
                thickness_units="screen")

        self._floor.show(key, make)

    # --- the selected object --------------------------------------------------------------

    def selected(self, d: InstanceDrawing | None) -> None:
        """The tab's selected outline, white and wider, over the shared outlines."""
        f = self.shared.frame
        key = None if d is None or not len(d.segments) else (d.uid, d.segments.tobytes(), f)

        def make() -> viser.LineSegmentsHandle | None:
            if d is None:
                return None
            points = f.to_world(np.asarray(d.segments).reshape(-1, 2)).reshape(-1, 2, 3)
            colors = np.tile(np.array(SELECTED_OUTLINE, np.uint8), (len(points), 2, 1))
            return self.scene.add_line_segments(
                "/tab/selected", points, colors=colors, thickness=SELECTED_LINE_WIDTH, thickness_units="screen",
                position=(0.0, 0.0, Z_FILL + 2 * Z_STEP))

        self._selected.show(key, make)

    def label(self, uid: str | None) -> None:
        """The selected object's label always shows: where the shared layout left it out,
        this tab shows it at its spot (a tab's node of the same name hides the shared one)."""
        state = self.shared.label_of(uid) if uid is not None else None
        f = self.shared.frame
        key = (uid, state, f) if state is not None and not state[2] else None

        def make() -> viser.LabelHandle | None:
            if state is None or uid is None:
                return None
            at = tuple(f.to_world([state[1]], Z_TOP)[0])
            return self.scene.add_label(f"/labels/{uid}", state[0], position=at, anchor="center-center",
                                        font_screen_scale=0.85)

        self._label.show(key, make)

    # --- vertex handles of the selected object --------------------------------------------

    def _clear_handles(self) -> None:
        if self._handles is not None:
            self._handles.remove()
        self._handles, self._handles_key, self.handle_owner, self.handle_map = None, None, None, ()

    def handles(self, handles: VertexHandles | None, active: tuple[int, int, int] | None) -> None:
        """The selected object's :class:`~cepb_annotate.view.scene.VertexHandles`; the active one
        (last clicked or dragged, what Delete removes) in another colour."""
        if handles is None or not handles.points:
            self._clear_handles()
            return
        key = (handles, active, self.shared.frame)
        if self._handles_key == key:
            return
        keys = tuple(handles.where)
        positions = self.shared.frame.to_world(handles.points, Z_TOP)
        colors = np.array([HANDLE_SELECTED if k == active else HANDLE_COLOR for k in keys], np.uint8)
        if self._handles is not None and self.handle_owner == handles.uid and self.handle_map == keys:
            self._handles.batched_positions = positions
            self._handles.batched_colors = colors
        else:
            if self._handles is not None:
                self._handles.remove()
            vertices, faces = self._disk
            self._handles = self.scene.add_batched_meshes_simple(
                "/handles", vertices, faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(keys), 1)),
                batched_positions=positions, batched_colors=colors, lod="off", material="toon3",
                cast_shadow=False, receive_shadow=False)
            self._handles.on_drag(self._on_drag)
        self._handles_key, self.handle_owner, self.handle_map = key, handles.uid, keys

    # --- the outline being drawn ------------------------------------------------------------

    def draft(self, draft: DraftDrawing | None) -> None:
        """The open polyline in magenta, the edge closing would add dimmer, the points as dots."""
        parts = (self._draft_line, self._draft_closing, self._draft_points)
        if draft is None or len(draft.points) == 0:
            for part in parts:
                part.clear()
            return
        d, scene, f = draft, self.scene, self.shared.frame

        def line(name: str, seg: np.ndarray, rgb: tuple[int, int, int], width: float
                 ) -> Callable[[], viser.LineSegmentsHandle]:
            world = f.to_world(seg.reshape(-1, 2), Z_TOP).reshape(-1, 2, 3)
            return lambda: scene.add_line_segments(name, world, colors=rgb, thickness=width, thickness_units="screen")

        def points() -> viser.BatchedMeshHandle:
            pts = f.to_world(d.points, Z_TOP * 1.5)
            colors = np.array([HANDLE_SELECTED] + [d.color] * (len(pts) - 1), np.uint8)
            vertices, faces = self._small_disk
            return scene.add_batched_meshes_simple(
                "/draft/points", vertices, faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(pts), 1)),
                batched_positions=pts, batched_colors=colors, lod="off", material="toon3",
                cast_shadow=False, receive_shadow=False)

        if len(d.segments):
            self._draft_line.show((d.segments.tobytes(), d.color, f), line("/draft/line", d.segments, d.color, 3.0))
        else:
            self._draft_line.clear()
        if d.closing is not None:
            self._draft_closing.show((d.closing.tobytes(), f), line("/draft/closing", d.closing, (255, 170, 255), 1.5))
        else:
            self._draft_closing.clear()
        self._draft_points.show((np.asarray(d.points).tobytes(), d.color, f), points)


def click_marks(frame: PhotoFrame, clicks: Sequence[tuple[float, float]], negatives: Sequence[tuple[float, float]],
                *, edge: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The assist's clicks as line segments in the world (N x 2 x 3) and their colours
    (N x 2 x 3): a plus at each click on the object, a cross at each click off it; with
    ``edge``, the dark stroke drawn wider under them (a little longer, a little lower)."""
    r = max(frame.width, frame.height) / 60.0 * (1.15 if edge else 1.0)
    out, colors = [], []
    for points, arms, color in ((clicks, ((r, 0.0), (0.0, r)), CLICK_COLOR),
                                (negatives, ((r, r), (r, -r)), NEGATIVE_COLOR)):
        pts = np.asarray(points, float).reshape(-1, 2)
        for d in arms:
            ends = np.stack([pts - d, pts + d], axis=1).reshape(-1, 2)
            out.append(frame.to_world(ends, Z_CLICKS if edge else Z_CLICKS + 0.002).reshape(-1, 2, 3))
            colors.append(np.broadcast_to(np.asarray(MARK_EDGE if edge else color, np.uint8), (len(pts), 2, 3)))
    return np.concatenate(out), np.concatenate(colors)


def floor_segments(frame: PhotoFrame, corners: Sequence[tuple[float, float]], *, closed: bool) -> np.ndarray:
    """The box floor's lines in the world (N x 2 x 3): the corners joined in order (and the
    last to the first when ``closed``), and a cross at each corner."""
    pts = np.asarray(corners, float).reshape(-1, 2)
    segs = []
    if len(pts) >= 2:
        ends = np.roll(pts, -1, axis=0) if closed else pts[1:]
        segs.append(np.stack([pts[: len(ends)], ends], axis=1))
    r = max(frame.width, frame.height) / 80.0
    for d in ((r, r), (r, -r)):
        segs.append(np.stack([pts - d, pts + d], axis=1))
    return frame.to_world(np.concatenate(segs).reshape(-1, 2), Z_FLOOR).reshape(-1, 2, 3)


def fill_picture(instances: Sequence[InstanceDrawing], outlines: Mapping[str, Outline], width: int, height: int,
                 max_side: int = FILL_PICTURE_SIDE) -> np.ndarray:
    """The objects' fills as one RGBA picture: each pixel in the colour of the front-most
    object covering it, more opaque where more objects overlap.

    ``instances`` come back to front (the order of :func:`cepb_annotate.view.scene.scene_drawing`),
    so painting them in turn leaves the front-most on top. Each part is filled with its
    holes by the even-odd rule, as the app's hit test reads an outline. Integer painting
    and table look-ups keep this to a few milliseconds for forty objects (it runs on
    every drag step). Beyond 255 objects the rest are left unfilled (outlines still show).
    """
    s = min(1.0, max_side / max(width, height, 1))
    w, h = max(1, round(width * s)), max(1, round(height * s))
    top = np.zeros((h, w), np.uint8)  # 0: no object; k: the k-th painted object
    layers = np.zeros((h, w), np.uint8)  # how many objects cover the pixel
    colors = np.zeros((256, 4), np.uint8)
    count = 0
    for d in instances:
        outline = outlines.get(d.uid) or ()
        rings = [np.round(np.asarray(ring, dtype=np.float64) * s * 8).astype(np.int32)
                 for part in outline for ring in part if len(ring) >= 3]
        if not rings or count >= 255:
            continue
        count += 1
        colors[count] = (*d.color, round(255 * d.opacity))
        cv2.fillPoly(top, rings, count, lineType=cv2.LINE_8, shift=3)
        allpts = np.concatenate(rings) // 8
        x0, y0 = np.maximum(allpts.min(axis=0), 0)
        x1, y1 = np.minimum(allpts.max(axis=0) + 2, (w, h))
        if x1 > x0 and y1 > y0:
            mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
            cv2.fillPoly(mask, [r - np.array([x0, y0], np.int32) * 8 for r in rings], 1,
                         lineType=cv2.LINE_8, shift=3)
            cv2.add(layers[y0:y1, x0:x1], mask, dst=layers[y0:y1, x0:x1])
    rgba = np.empty((h, w, 4), np.uint8)
    for c in range(4):
        rgba[..., c] = cv2.LUT(top, colors[:, c])
    # Each layer under the front one takes a tenth of what still shows through it.
    through = (255.0 * np.power(0.9, np.maximum(np.arange(256) - 1, 0))).astype(np.uint8)
    shown = cv2.multiply(255 - rgba[..., 3], cv2.LUT(layers, through), scale=1 / 255)
    # Hatching, not a wash: between the stripes the object keeps its own colour, so the
    # occlusion colour never mixes with it (a red object under green would read as brown).
    stripes = _stripes(w, h)
    rgba[..., 3] = np.where((top > 0) & stripes, np.minimum(255, (255 - shown).astype(np.uint16) * 2), 0)
    return rgba


@functools.lru_cache(maxsize=4)
def _stripes(width: int, height: int) -> np.ndarray:
    """The fill picture's hatching (a stripe every ~0.7 % of its long side)."""
    mask = hatch_mask(width, height, max(6, round(max(width, height) / 140)))
    mask.setflags(write=False)
    return mask
