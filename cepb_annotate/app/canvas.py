"""The photo in the viser scene: placement, camera, and the mapping between clicks and pixels.

The photo lies in the world XY plane, centred at the origin, one world unit being
:attr:`PhotoFrame.scale` photo pixels, seen from +z with +y up (viser's default camera
conventions make this the one view that never hits an orbit pole). Every coordinate the
app hands to the session is a full-resolution photo pixel: a photo larger than
:data:`MAX_TEXTURE_SIDE` is only *shown* downscaled, its world size stays the same.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Sequence, TypeVar

import numpy as np
import viser

from cepb_annotate.formats.images import downscale

Vector = Sequence[float] | np.ndarray
"""A point or direction in the world (x, y, z), as viser gives it or as an array."""

MAX_TEXTURE_SIDE = 4096
"""The largest photo side sent to the browser (the usual WebGL texture limit)."""

WORLD_LONG_SIDE = 4.0
"""The photo's long side in world units: small enough for viser's default near/far planes."""

FOV = np.deg2rad(20.0)
"""A narrow field of view: close to an orthographic look, so overlays at small z show no parallax."""

MARGIN = 1.06
"""How much room "fit" leaves around the photo."""

# 180 degrees about X: viser draws images for a camera looking down -z with y down; this
# turns the photo so that its top row is at +y when seen from +z.
PHOTO_WXYZ = (0.0, 1.0, 0.0, 0.0)


@dataclass(frozen=True)
class PhotoFrame:
    """Where a photo of ``width`` x ``height`` pixels sits in the world."""

    width: int
    height: int

    @property
    def scale(self) -> float:
        """Photo pixels per world unit."""
        return max(self.width, self.height) / WORLD_LONG_SIDE

    def to_world(self, points: Sequence[Sequence[float]] | np.ndarray, z: float = 0.0) -> np.ndarray:
        """Photo pixels (N x 2) to world points (N x 3) on the plane at height ``z``."""
        uv = np.asarray(points, dtype=float).reshape(-1, 2)
        s = self.scale
        return np.column_stack(
            [(uv[:, 0] - self.width / 2) / s, -(uv[:, 1] - self.height / 2) / s, np.full(len(uv), z)]
        )

    def to_pixel(self, x: float, y: float) -> tuple[float, float]:
        """A world point's photo pixel."""
        return (x * self.scale + self.width / 2, -y * self.scale + self.height / 2)

    def ray_to_pixel(self, origin: Vector, direction: Vector) -> tuple[float, float] | None:
        """Where a click ray meets the photo plane, in photo pixels; None if it never does."""
        o = np.asarray(origin, dtype=float)
        d = np.asarray(direction, dtype=float)
        if abs(d[2]) < 1e-12:
            return None
        t = -o[2] / d[2]
        if t <= 0:
            return None
        p = o + t * d
        return self.to_pixel(float(p[0]), float(p[1]))

    def drag_to_pixel(self, camera_position: Vector, point: Vector) -> tuple[float, float] | None:
        """The pixel under a dragged point: viser reports it on a camera-facing plane, so
        cast the ray from the camera through it back onto the photo."""
        c = np.asarray(camera_position, dtype=float)
        return self.ray_to_pixel(c, np.asarray(point, dtype=float) - c)

    def pixels_per_screen_pixel(self, camera: viser.CameraHandle) -> float:
        """How many photo pixels one screen pixel covers at the photo plane for a client camera."""
        distance = abs(float(np.asarray(camera.position)[2]))
        height = max(1, int(getattr(camera, "image_height", 0) or 800))
        return distance * 2.0 * np.tan(float(camera.fov) / 2.0) * self.scale / height

    def fit_distance(self, aspect: float) -> float:
        """Camera height that shows the whole photo in a view of the given aspect (w / h)."""
        half_h = self.height / self.scale / 2.0
        half_w = self.width / self.scale / 2.0
        t = np.tan(FOV / 2.0)
        return MARGIN * max(half_h / t, half_w / (t * max(aspect, 1e-3)))

    def fit(self, camera: viser.CameraHandle | viser.InitialCameraConfig, aspect: float | None = None) -> None:
        """Point a viser camera (a client's or the server's initial one) straight at the photo."""
        if aspect is None:
            aspect = float(getattr(camera, "aspect", 0) or 1.6)
        # The order matters: viser derives the orientation from position and look-at,
        # then the up direction; setting look-at first flipped the view in testing.
        camera.fov = float(FOV)
        camera.near = 0.05
        camera.far = 200.0
        camera.position = (0.0, 0.0, self.fit_distance(aspect))
        camera.look_at = (0.0, 0.0, 0.0)
        if hasattr(camera, "up_direction"):
            camera.up_direction = (0.0, 1.0, 0.0)
        else:
            camera.up = (0.0, 1.0, 0.0)


def display_pixels(pixels: np.ndarray) -> np.ndarray:
    """The photo as sent to the browser: at most :data:`MAX_TEXTURE_SIDE` on its long side."""
    small, _factor = downscale(pixels, max_side=MAX_TEXTURE_SIDE)
    return small


def disk_mesh(radius: float, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A flat disk in the XY plane (vertices, faces): the shape of a vertex handle."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rim = np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)])
    vertices = np.vstack([[0.0, 0.0, 0.0], rim]).astype(np.float32)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)], dtype=np.int32)
    return vertices, faces


H = TypeVar("H", bound=viser.SceneNodeHandle)


class Redrawn(Generic[H]):
    """One scene node that is replaced when what it shows changes, and only then.

    The one rule for the app's replaced overlays (a tab's selected outline and label, the
    outline being drawn, the highlighted overlap, a prediction): :meth:`show` compares a
    key of what would be drawn with the last one; when it differs, the old node goes and
    ``make()`` adds the new one (``make`` may return None: nothing to draw). A key of None
    means "nothing shown".
    """

    def __init__(self) -> None:
        self.node: H | None = None
        self.key: object = None

    def show(self, key: object, make: Callable[[], H | None]) -> bool:
        """Redraw when ``key`` changed (True then); nothing is drawn for a key of None."""
        if key == self.key:
            return False
        self.key = key
        self._remove()
        if key is not None:
            self.node = make()
        return True

    def clear(self) -> None:
        """Remove the node and forget the key (the next :meth:`show` draws again)."""
        self.key = None
        self._remove()

    def _remove(self) -> None:
        if self.node is not None:
            self.node.remove()
            self.node = None
