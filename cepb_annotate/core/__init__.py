"""The pure core: the catalog, the domain model, outlines, occlusion, scoring (the final
phase tests, the intermediate phases, Stage 3's sequence check, the Vision IoU and
matching), checks, edits, the colour scale, what a submission needs of its details, and
the depth order suggested by the photo and the depth image with the score's range over its
unsure pairs.

No I/O beyond the packaged catalog (read through :mod:`importlib.resources`), no viser,
no OpenCV, no pycocotools, no Pillow. May import: the standard library, numpy, shapely,
pyyaml, and other modules of this subpackage only.
"""
