"""Synthetic clutter scenes (real-size objects thrown into the clear box), their pictures,
and the difficulty study over many random throws.

May import: :mod:`cepb_annotate.core`, numpy, shapely; the pictures (``render``, ``plot``)
also Pillow and OpenCV; the z-buffer's kernels (``zbuffer``) numba.
"""
