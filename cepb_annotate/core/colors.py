"""The occluded-fraction colour scale: one scale for every picture (the app's drawing and
the submission's overlay pictures).

Green (0 %) through yellow (50 %) to red (100 %), interpolated in OKLab; grey for an
outline whose occluded fraction could not be measured. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

OCCLUSION_RAMP: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (0, 158, 115)),  # bluish green (Okabe-Ito): clearly apart from red for deuteranopes
    (0.5, (240, 228, 66)),  # yellow (Okabe-Ito), the lightest stop
    (1.0, (190, 30, 45)),  # dark crimson: darker than the green, so lightness still orders the ends
)
"""Anchor colours of the occluded-fraction scale, interpolated in OKLab.

Green (0 %) through yellow (50 %) to red (100 %), chosen from the Okabe-Ito palette so
the ends differ in lightness and in the blue-yellow axis, not only in red-green."""


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


_M1 = np.array([[0.4122214708, 0.5363325363, 0.0514459929],
                [0.2119034982, 0.6806995451, 0.1073969566],
                [0.0883024619, 0.2817188376, 0.6299787005]])
_M2 = np.array([[0.2104542553, 0.7936177850, -0.0040720468],
                [1.9779984951, -2.4285922050, 0.4505937099],
                [0.0259040371, 0.7827717662, -0.8086757660]])


def _to_oklab(rgb: np.ndarray) -> np.ndarray:
    return np.cbrt(_srgb_to_linear(rgb / 255.0) @ _M1.T) @ _M2.T


def _from_oklab(lab: np.ndarray) -> np.ndarray:
    lms = (lab @ np.linalg.inv(_M2).T) ** 3
    return np.round(_linear_to_srgb(lms @ np.linalg.inv(_M1).T) * 255.0)


_STOPS = np.array([s for s, _ in OCCLUSION_RAMP])
_LAB = _to_oklab(np.array([c for _, c in OCCLUSION_RAMP], dtype=float))


def occlusion_colors(fractions: Sequence[float] | np.ndarray) -> np.ndarray:
    """The colours of many occluded fractions, as an (n, 3) uint8 array (values outside [0, 1] clamp)."""
    x = np.clip(np.asarray(fractions, dtype=float), 0.0, 1.0)
    lab = np.stack([np.interp(x, _STOPS, _LAB[:, k]) for k in range(3)], axis=-1)
    return _from_oklab(lab).astype(np.uint8)


UNMEASURED_COLOR = (150, 150, 150)
"""The colour of an outline whose occluded fraction could not be measured."""


def occlusion_color(fraction: float | None) -> tuple[int, int, int]:
    """The colour of one occluded fraction: green at 0, yellow at 0.5, red at 1; grey for None."""
    if fraction is None:
        return UNMEASURED_COLOR
    r, g, b = occlusion_colors([fraction])[0]
    return int(r), int(g), int(b)


def hatch_mask(width: int, height: int, period: int, *, x0: int = 0, y0: int = 0) -> np.ndarray:
    """Diagonal stripes, a third of every ``period`` pixels (True on a stripe), for the
    picture region starting at ``(x0, y0)``: fills are drawn as hatching in the scale's
    colour, so that between the stripes the object shows in its own colour (a red object
    under a green fill would read as brown)."""
    period = max(3, int(period))
    yy, xx = np.mgrid[y0:y0 + height, x0:x0 + width]
    return (xx + yy) % period < max(1, period // 3)


LABEL_COLOR = (0, 158, 115)
"""A Vision photo's labelled instance (the scale's green)."""
PREDICTION_COLOR = (204, 121, 167)
"""The system's prediction on a Vision photo (Okabe-Ito reddish purple: apart from the
label's green for every common colour vision)."""
