"""The z-buffer's arithmetic, compiled (numba): the depth of an object's nearest surface
at a pixel, bounds on it over a tile of pixels, and a scene's z-buffer over the pixels
where its silhouettes overlap.

One rule in one place: :mod:`cepb_annotate.synth.visibility` packs a scene's surfaces
into the flat tables below and calls these kernels, for the rendered photo
(:func:`object_depth_px`) and for the geometry-only ranks (:func:`overlap_zbuffer`)
alike, so both read the very same depths. The arithmetic is that of the half-space form
described in :mod:`cepb_annotate.synth.visibility`, operation for operation.

The tables (one scene):

* ``part_f[p]``: ``cap_hi, cap_lo, x0, y0, x1, y1, inside_depth, margin`` of part ``p``
  (its q caps, its photo box, the depth of an open container's inside, the bounds' margin);
* ``part_i[p]``: ``f0, f1, b1, t1, v0, v1``: its front rows are ``f0 .. f1 - 1`` of
  ``rows``, its back rows ``f1 .. b1 - 1``, its rows through the camera ``b1 .. t1 - 1``;
  an open container's rim polygon is ``rim[v0 .. v1 - 1]`` (``v0 == v1``: none);
* ``rows[k]``: ``a, b, c`` of the affine function ``a u + b v + c`` of a pixel's ray;
* ``obj_parts[i] .. obj_parts[i + 1] - 1``: the parts of object ``i``; ``near[i]``,
  ``far[i]``: the depths of its top and base;
* ``cam``: ``cx, cy, fx, fy``.

Compiled once per machine and cached beside this file (numba's ``cache=True``): a new
process, a study worker or a test run loads the machine code instead of compiling it.

May import: numpy, numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _max_affine(rows: np.ndarray, k0: int, k1: int, u: float, v: float) -> float:
    """The maximum over ``rows[k0:k1]`` of ``a u + b v + c`` at the ray ``(u, v)``."""
    m = -np.inf
    for k in range(k0, k1):
        val = u * rows[k, 0] + v * rows[k, 1] + rows[k, 2]
        if val > m:
            m = val
    return m


@_jit
def _part_depth(p: int, u: float, v: float, part_f: np.ndarray, part_i: np.ndarray, rows: np.ndarray) -> float:
    """Where the ray ``(u, v)`` enters part ``p`` (inf: it misses)."""
    f0, f1, b1, t1 = part_i[p, 0], part_i[p, 1], part_i[p, 2], part_i[p, 3]
    q_hi = part_f[p, 0]
    q_lo = part_f[p, 1]
    if f1 > f0:
        q_hi = min(q_hi, -_max_affine(rows, f0, f1, u, v))
    if b1 > f1:
        q_lo = max(q_lo, _max_affine(rows, f1, b1, u, v))
    hit = q_hi >= q_lo
    if t1 > b1:  # a face through the camera: the ray must be on its inner side
        hit = hit and _max_affine(rows, b1, t1, u, v) <= 0
    return 1.0 / q_hi if hit else np.inf


@_jit
def _inside_rim(p: int, x: float, y: float, part_i: np.ndarray, rim: np.ndarray) -> bool:
    """Whether a point lies inside part ``p``'s rim polygon (convex, either orientation;
    the boundary counts in)."""
    v0, v1 = part_i[p, 4], part_i[p, 5]
    pos = True
    neg = True
    for k in range(v0, v1):
        j = k + 1 if k + 1 < v1 else v0
        cross = (rim[j, 0] - rim[k, 0]) * (y - rim[k, 1]) - (rim[j, 1] - rim[k, 1]) * (x - rim[k, 0])
        pos = pos and cross >= 0
        neg = neg and cross <= 0
    return pos or neg


@_jit
def _depth_at(i: int, col: int, row: int, cam: np.ndarray, near: np.ndarray, far: np.ndarray, obj_parts: np.ndarray,
              part_f: np.ndarray, part_i: np.ndarray, rows: np.ndarray, rim: np.ndarray) -> float:
    """The depth of object ``i``'s nearest surface at the centre of pixel ``(row, col)``."""
    px = col + 0.5
    py = row + 0.5
    u = (px - cam[0]) / cam[2]
    v = (py - cam[1]) / cam[3]
    depth = np.inf
    for p in range(obj_parts[i], obj_parts[i + 1]):
        if not (px >= part_f[p, 2] and px <= part_f[p, 4] and py >= part_f[p, 3] and py <= part_f[p, 5]):
            continue
        d = _part_depth(p, u, v, part_f, part_i, rows)
        if part_i[p, 5] > part_i[p, 4] and np.isfinite(d) and _inside_rim(p, px, py, part_i, rim):
            d = part_f[p, 6]
        depth = min(depth, d)
    # A ray the parts miss by rounding reads the base; every depth within the object's range.
    if not np.isfinite(depth):
        depth = far[i]
    return min(max(depth, near[i]), far[i])


@_jit
def object_depth_px(i: int, cols: np.ndarray, rows_px: np.ndarray, cam: np.ndarray, near: np.ndarray,
                    far: np.ndarray, obj_parts: np.ndarray, part_f: np.ndarray, part_i: np.ndarray,
                    rows: np.ndarray, rim: np.ndarray) -> np.ndarray:
    """The depth of object ``i``'s nearest surface at pixel centres ``(cols + 0.5, rows_px + 0.5)``."""
    out = np.empty(len(cols))
    for k in range(len(cols)):
        out[k] = _depth_at(i, cols[k], rows_px[k], cam, near, far, obj_parts, part_f, part_i, rows, rim)
    return out


@_jit
def _rim_tile_sides(p: int, x0: float, x1: float, y0: float, y1: float, part_i: np.ndarray,
                    rim: np.ndarray) -> tuple[bool, bool]:
    """Whether every pixel centre of the rectangle ``x0..x1, y0..y1`` is certainly inside
    part ``p``'s rim polygon, and whether every one is certainly outside (by a margin far
    beyond rounding)."""
    v0, v1 = part_i[p, 4], part_i[p, 5]
    area2 = 0.0
    big = 0.0
    longest = 0.0
    for k in range(v0, v1):
        j = k + 1 if k + 1 < v1 else v0
        area2 += rim[k, 0] * rim[j, 1] - rim[j, 0] * rim[k, 1]
        big = max(big, abs(rim[k, 0]), abs(rim[k, 1]))
        longest = max(longest, math.hypot(rim[j, 0] - rim[k, 0], rim[j, 1] - rim[k, 1]))
    sign = 1.0 if area2 >= 0 else -1.0
    margin = 1e-6 * (big + 1.0) * longest
    inside = True
    outside = False
    for k in range(v0, v1):
        j = k + 1 if k + 1 < v1 else v0
        ex, ey = rim[j, 0] - rim[k, 0], rim[j, 1] - rim[k, 1]
        least = np.inf
        most = -np.inf
        for x in (x0, x1):
            for y in (y0, y1):
                cross = sign * (ex * (y - rim[k, 1]) - ey * (x - rim[k, 0]))
                least = min(least, cross)
                most = max(most, cross)
        inside = inside and least > margin
        outside = outside or most < -margin
    return inside, outside


@_jit
def _max_affine_range(rows: np.ndarray, k0: int, k1: int, ua: float, ub: float, va: float,
                      vb: float) -> tuple[float, float]:
    """The least and the largest, on the tile ``[ua, ub] x [va, vb]`` of ray coordinates,
    of the maximum of the affine functions ``a u + b v + c`` of ``rows[k0:k1]``: each
    function is least (largest) on a tile where each of its terms is, at its corners."""
    m_least = -np.inf
    m_most = -np.inf
    for k in range(k0, k1):
        a, b, c = rows[k, 0], rows[k, 1], rows[k, 2]
        au, bu, av, bv = ua * a, ub * a, va * b, vb * b
        m_least = max(m_least, min(au, bu) + min(av, bv) + c)
        m_most = max(m_most, max(au, bu) + max(av, bv) + c)
    return m_least, m_most


@_jit
def tile_bounds(i: int, tx: int, ty: int, size: int, slack: float, cam: np.ndarray, near: np.ndarray,
                far: np.ndarray, obj_parts: np.ndarray, part_f: np.ndarray, part_i: np.ndarray, rows: np.ndarray,
                rim: np.ndarray) -> tuple[float, float]:
    """Bounds ``(lo, hi)`` on every depth :func:`object_depth_px` gives for object ``i`` at
    the pixels of the ``size x size`` tile whose first pixel is ``(tx, ty)``, with a
    relative ``slack`` (far beyond the rounding of the per-pixel arithmetic).

    Each of a part's q bounds is the extreme of affine functions of the ray, and an affine
    function's range on a tile is that of the tile's corners: so the range of the entry
    point on the tile, and whether every ray of the tile certainly hits (or misses) the
    part, follow from four evaluations per face."""
    lo = np.inf
    hi = np.inf
    x0, x1 = tx + 0.5, tx + (size - 0.5)
    y0, y1 = ty + 0.5, ty + (size - 0.5)
    ua, ub = (x0 - cam[0]) / cam[2], (x1 - cam[0]) / cam[2]
    va, vb = (y0 - cam[1]) / cam[3], (y1 - cam[1]) / cam[3]
    for p in range(obj_parts[i], obj_parts[i + 1]):
        bx0, by0, bx1, by1 = part_f[p, 2], part_f[p, 3], part_f[p, 4], part_f[p, 5]
        if not (x1 >= bx0 and x0 <= bx1 and y1 >= by0 and y0 <= by1):
            continue  # no pixel centre of the tile can see it
        f0, f1, b1, t1 = part_i[p, 0], part_i[p, 1], part_i[p, 2], part_i[p, 3]
        cap_hi, cap_lo, margin = part_f[p, 0], part_f[p, 1], part_f[p, 7]
        if t1 > b1 or not (np.isfinite(cap_hi) and np.isfinite(cap_lo)):
            lo = 0.0  # not bounded here: anything from the top
            continue
        within = x0 >= bx0 and x1 <= bx1 and y0 >= by0 and y1 <= by1
        qhi_lo = cap_hi
        qhi_hi = cap_hi
        qlo_lo = cap_lo
        qlo_hi = cap_lo
        if f1 > f0:
            m_least, m_most = _max_affine_range(rows, f0, f1, ua, ub, va, vb)
            qhi_lo = min(cap_hi, -m_most)
            qhi_hi = min(cap_hi, -m_least)
        if b1 > f1:
            m_least, m_most = _max_affine_range(rows, f1, b1, ua, ub, va, vb)
            qlo_lo = max(cap_lo, m_least)
            qlo_hi = max(cap_lo, m_most)
        hit = within and qhi_lo > qlo_hi + margin
        miss = qhi_hi < qlo_lo - margin
        d_lo = (1.0 / qhi_hi if qhi_hi > 0 else 0.0) * (1 - slack)
        d_hi = (1.0 / qhi_lo if qhi_lo > 0 else np.inf) * (1 + slack)
        if part_i[p, 5] > part_i[p, 4]:
            # The inside shows where the ray hits and the pixel is within the rim's polygon.
            rim_in, rim_out = _rim_tile_sides(p, x0, x1, y0, y1, part_i, rim)
            inside_depth = part_f[p, 6]
            if rim_in:
                d_lo = inside_depth
                d_hi = inside_depth
            elif not rim_out:
                d_lo = min(d_lo, inside_depth)
                d_hi = max(d_hi, inside_depth)
        if not miss:
            lo = min(lo, d_lo)
        if hit:
            hi = min(hi, d_hi)
    # A ray that meets no part reads the base; every depth is clipped to the object's range.
    if not np.isfinite(lo):
        lo = far[i]
    if not np.isfinite(hi):
        hi = far[i]
    return min(max(lo, near[i]), far[i]), min(max(hi, near[i]), far[i])


@_jit
def tile_bounds_many(i: int, tx: np.ndarray, ty: np.ndarray, size: int, slack: float, cam: np.ndarray,
                     near: np.ndarray,
                     far: np.ndarray, obj_parts: np.ndarray, part_f: np.ndarray, part_i: np.ndarray,
                     rows: np.ndarray, rim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tile_bounds` of several tiles."""
    lo = np.empty(len(tx))
    hi = np.empty(len(tx))
    for k in range(len(tx)):
        lo[k], hi[k] = tile_bounds(i, tx[k], ty[k], size, slack, cam, near, far, obj_parts, part_f, part_i, rows,
                                   rim)
    return lo, hi


@_jit
def silhouette_spans(seg: np.ndarray, seg_poly: np.ndarray, poly_geom: np.ndarray,
                     windows: np.ndarray) -> np.ndarray:
    """The pixel-centre rule of :func:`cepb_annotate.core.raster.geometry_masks`, as spans.

    ``seg[k]`` is an edge ``x0, y0, x1, y1`` of a ring of polygon ``seg_poly[k]`` (edges
    of a polygon consecutive), polygon ``q`` belongs to geometry ``poly_geom[q]``, whose
    window is ``windows[g] = r0, r1, c0, c1``. Returns rows ``row, geometry, c_start, c_end``:
    the pixels ``c_start .. c_end - 1`` of photo row ``row`` whose centres are inside
    (even-odd over a polygon's rings; a geometry's polygons' spans may overlap). The
    crossings are computed as the rasteriser computes them, so the pixels are its pixels."""
    m = len(seg)
    first = np.empty(m, np.int64)
    count = np.empty(m, np.int64)
    total = 0
    for k in range(m):
        g = poly_geom[seg_poly[k]]
        r0, r1 = windows[g, 0], windows[g, 1]
        y0, y1 = seg[k, 1], seg[k, 3]
        lo, hi = min(y0, y1), max(y0, y1)
        a = int(min(max(math.ceil(lo - 0.5), r0), r1))
        b = int(min(max(math.ceil(hi - 0.5), r0), r1))  # rows with lo <= centre < hi
        first[k] = a
        count[k] = max(b - a, 0)
        total += count[k]
    out = np.empty((total // 2 + 1, 4), np.int64)
    n_out = 0
    k0 = 0
    while k0 < m:
        q = seg_poly[k0]
        k1 = k0
        n_cross = 0
        while k1 < m and seg_poly[k1] == q:
            n_cross += count[k1]
            k1 += 1
        if n_cross:
            g = poly_geom[q]
            r_lo = windows[g, 1]
            r_hi = windows[g, 0]
            for k in range(k0, k1):
                if count[k]:
                    r_lo = min(r_lo, first[k])
                    r_hi = max(r_hi, first[k] + count[k])
            # crossings bucketed by row, then sorted along each row
            per_row = np.zeros(r_hi - r_lo + 1, np.int64)
            for k in range(k0, k1):
                for r in range(first[k], first[k] + count[k]):
                    per_row[r - r_lo + 1] += 1
            for r in range(1, len(per_row)):
                per_row[r] += per_row[r - 1]
            fill = per_row[:-1].copy()
            xs = np.empty(n_cross)
            for k in range(k0, k1):
                x0, y0, x1, y1 = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
                for r in range(first[k], first[k] + count[k]):
                    t = (r + 0.5 - y0) / (y1 - y0)
                    xs[fill[r - r_lo]] = x0 + t * (x1 - x0)
                    fill[r - r_lo] += 1
            c0, c1 = windows[g, 2], windows[g, 3]
            for r in range(r_hi - r_lo):
                s, e = per_row[r], per_row[r + 1]
                for j in range(s + 1, e):  # insertion sort: a row crosses a polygon a few times
                    x = xs[j]
                    h = j - 1
                    while h >= s and xs[h] > x:
                        xs[h + 1] = xs[h]
                        h -= 1
                    xs[h + 1] = x
                for j in range(s, e - 1, 2):
                    a = int(min(max(math.ceil(xs[j] - 0.5), c0), c1))
                    b = int(min(max(math.ceil(xs[j + 1] - 0.5), c0), c1))
                    if b > a:
                        if n_out == len(out):
                            grown = np.empty((2 * len(out), 4), np.int64)
                            grown[:n_out] = out
                            out = grown
                        out[n_out, 0] = r + r_lo
                        out[n_out, 1] = g
                        out[n_out, 2] = a
                        out[n_out, 3] = b
                        n_out += 1
        k0 = k1
    return out[:n_out]


_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DEBRUIJN_INDEX = np.zeros(64, np.int64)
for _k in range(64):
    _DEBRUIJN_INDEX[((1 << _k) * 0x03F79D71B4CB0A89 % (1 << 64)) >> 58] = _k


@_jit
def _bit_index(low: np.uint64) -> int:
    """The position of the single bit set in ``low``."""
    return _DEBRUIJN_INDEX[(low * _DEBRUIJN) >> np.uint64(58)]


@_jit
def _two_least(values: np.ndarray, members: np.ndarray, m: int) -> tuple[float, float]:
    """The least and the next least of ``values`` over ``members[:m]``."""
    first = np.inf
    second = np.inf
    for j in range(m):
        h = values[members[j]]
        if h < first:
            second = first
            first = h
        elif h < second:
            second = h
    return first, second


@_jit
def overlap_zbuffer(spans: np.ndarray, n: int, top: int, left: int, height: int, width: int, tile_px: int,
                    slack: float, cam: np.ndarray,
                    near: np.ndarray, far: np.ndarray, obj_parts: np.ndarray, part_f: np.ndarray,
                    part_i: np.ndarray, rows: np.ndarray, rim: np.ndarray,
                    want_label: bool) -> tuple[np.ndarray, int, np.ndarray]:
    """The z-buffer over the pixels two silhouettes or more cover (``spans`` from
    :func:`silhouette_spans`, within the window of ``height`` rows from ``top`` and
    ``width`` columns from ``left``).

    At each such pixel the object seen is the nearest of those whose silhouette covers
    it, a later object winning a tie (as in the rendered photo). A depth is computed
    only where bounds cannot tell: first each object's depth range (its top and base),
    then its :func:`tile_bounds` on the pixel's ``tile_px`` tile (with ``slack``); an
    object whose least depth is beyond another's largest cannot be the one seen. At most
    64 objects (one bit each per pixel).

    Returns ``counts[a, b]`` (overlap pixels of a and b where a is seen), the overlap
    pixels, and (``want_label``) who is seen at each overlap pixel of the window (-1
    elsewhere; else an empty array)."""
    counts = np.zeros((n, n), np.int64)
    overlap_px = 0
    label = np.full((height, width) if want_label else (0, 0), -1, np.int64)
    # the spans by row
    by_row = np.zeros(height + 1, np.int64)
    for k in range(len(spans)):
        by_row[spans[k, 0] - top + 1] += 1
    for r in range(height):
        by_row[r + 1] += by_row[r]
    order = np.empty(len(spans), np.int64)
    fill = by_row[:-1].copy()
    for k in range(len(spans)):
        r = spans[k, 0] - top
        order[fill[r]] = k
        fill[r] += 1
    tiles_x = (width + tile_px - 1) // tile_px
    band = np.zeros((tile_px, tiles_x * tile_px), np.uint64)
    tile_lo = np.empty(n)
    tile_hi = np.empty(n)
    known_on = np.full(n, -1, np.int64)  # the tile each object's tile_lo, tile_hi are of
    tile = -1
    cand = np.empty(n, np.int64)
    members = np.empty(n, np.int64)
    m = 0  # the objects of the last overlap pixel are members[:m]
    run_seen = 0  # a run of its pixels where run_seen is seen, not counted yet
    run_n = 0
    for band_top in range(0, height, tile_px):
        band_rows = min(tile_px, height - band_top)
        c_min = width
        c_max = 0
        for r in range(band_rows):
            for j in range(by_row[band_top + r], by_row[band_top + r + 1]):
                k = order[j]
                bit = np.uint64(1) << np.uint64(spans[k, 1])
                a, b = spans[k, 2] - left, spans[k, 3] - left
                c_min = min(c_min, a)
                c_max = max(c_max, b)
                for c in range(a, b):
                    band[r, c] |= bit
        for t in range(c_min // tile_px, (c_max + tile_px - 1) // tile_px):
            tc0 = t * tile_px
            tile += 1
            last = np.uint64(0)  # the objects of the last overlap pixel, and what the bounds said there:
            fixed = -1  # the object seen (-1: the depths of cand[:left_n] tell)
            left_n = 0
            for r in range(band_rows):
                for c in range(tc0, tc0 + tile_px):
                    bits = band[r, c]
                    if bits == 0 or (bits & (bits - np.uint64(1))) == 0:
                        continue  # no object, or one
                    if bits != last:  # the bounds depend on the objects and the tile only
                        for j in range(m):  # the run of pixels with the last objects and the same one seen
                            if members[j] != run_seen:
                                counts[run_seen, members[j]] += run_n
                        run_n = 0
                        last = bits
                        # the objects here, and the least and next least of their largest depths
                        m = 0
                        rest = bits
                        while rest:
                            low = rest & (~rest + np.uint64(1))
                            members[m] = _bit_index(low)
                            rest ^= low
                            m += 1
                        first, second = _two_least(far, members, m)
                        # an object can be the one seen only where its least depth is within the others' least bound
                        left_n = 0
                        for j in range(m):
                            i = members[j]
                            others = second if far[i] == first else first
                            if near[i] <= others:
                                left_n += 1
                                fixed = i
                        if left_n > 1:  # the depth ranges do not tell: the tile's bounds
                            for j in range(m):
                                i = members[j]
                                if known_on[i] != tile:
                                    tile_lo[i], tile_hi[i] = tile_bounds(i, left + tc0, top + band_top, tile_px,
                                                                         slack, cam, near, far, obj_parts, part_f,
                                                                         part_i, rows, rim)
                                    known_on[i] = tile
                            first, second = _two_least(tile_hi, members, m)
                            left_n = 0
                            for j in range(m):
                                i = members[j]
                                others = second if tile_hi[i] == first else first
                                if tile_lo[i] <= others:  # in order of the least depth
                                    h = left_n - 1
                                    while h >= 0 and tile_lo[cand[h]] > tile_lo[i]:
                                        cand[h + 1] = cand[h]
                                        h -= 1
                                    cand[h + 1] = i
                                    left_n += 1
                            fixed = cand[0] if left_n == 1 else -1
                    seen = fixed
                    if seen < 0:  # the depths of those left, nearest bound first: the nearest, a later object winning a tie
                        best = np.inf
                        for j in range(left_n):
                            i = cand[j]
                            if tile_lo[i] > best:
                                break  # it and those after it are farther than the nearest found
                            d = _depth_at(i, left + c, top + band_top + r, cam, near, far, obj_parts, part_f,
                                          part_i, rows, rim)
                            if d < best or (d == best and i > seen):
                                best = d
                                seen = i
                    overlap_px += 1
                    if seen != run_seen:
                        for j in range(m):
                            if members[j] != run_seen:
                                counts[run_seen, members[j]] += run_n
                        run_n = 0
                        run_seen = seen
                    run_n += 1
                    if want_label:
                        label[band_top + r, c] = seen
        band[:band_rows, max(c_min, 0):max(c_max, 0)] = 0
    for j in range(m):
        if members[j] != run_seen:
            counts[run_seen, members[j]] += run_n
    return counts, overlap_px, label
