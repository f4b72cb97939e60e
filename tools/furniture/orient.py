"""Measures where a piece's headboard and pillows (beds) or backrest (seats) are, from its
geometry alone, so that the manifest's orientation is ground truth rather than a guess.

Every measure is computed two ways, and a piece whose two ways disagree is an error.
"""

from __future__ import annotations

import numpy as np

SEATS = {"sofa", "armchair", "dining_chair", "office_chair", "bench", "toilet"}
AXES = {(0, 1): "+x", (0, -1): "-x", (2, 1): "+z", (2, -1): "-z"}
OPPOSITE = {"+x": "-x", "-x": "+x", "+z": "-z", "-z": "+z"}


def surface_samples(piece, spacing=0.02):
    """Points spread over the surface about `spacing` apart (deterministic barycentric grids),
    with the unit normal of the triangle each lies on."""
    pts, nrms = [], []
    for n in piece.nodes:
        for p in n.prims:
            t = p.pos[p.idx]
            if not len(t):
                continue
            e1 = t[:, 1] - t[:, 0]
            e2 = t[:, 2] - t[:, 0]
            cr = np.cross(e1, e2)
            area = 0.5 * np.linalg.norm(cr, axis=1)
            nrm = cr / np.maximum(2 * area[:, None], 1e-12)
            k = np.clip(np.ceil(np.sqrt(2 * area) / spacing), 1, 40).astype(int)
            for kk in np.unique(k):
                sel = k == kk
                ii, jj = np.meshgrid(np.arange(kk), np.arange(kk), indexing="ij")
                keep = ii + jj < kk
                a = (ii[keep] + 1 / 3) / kk
                b = (jj[keep] + 1 / 3) / kk
                tt = t[sel]
                q = tt[:, None, 0] + a[None, :, None] * (tt[:, None, 1] - tt[:, None, 0]) \
                    + b[None, :, None] * (tt[:, None, 2] - tt[:, None, 0])
                pts.append(q.reshape(-1, 3))
                nrms.append(np.repeat(nrm[sel], len(a), axis=0))
    return np.concatenate(pts), np.concatenate(nrms)


def _side(axis, sign):
    return AXES[(axis, 1 if sign > 0 else -1)]


def _frame(pts):
    lo, hi = pts.min(0), pts.max(0)
    return lo, hi, (lo + hi) / 2, np.maximum((hi - lo) / 2, 1e-9)


def _bed_axis(pts, a):
    """Headboard and pillow evidence along horizontal axis a (0 = x, 2 = z)."""
    lo, hi, c, half = _frame(pts)
    b = 2 - a
    s = (pts[:, a] - c[a]) / half[a]
    t = (pts[:, b] - c[b]) / half[b]
    y = pts[:, 1]
    # 1) headboard: the highest point near each end
    end_hi = {sg: float(y[(s * sg) > 0.8].max(initial=0.0)) for sg in (1, -1)}
    # 2) pillows: the top surface over the middle of the width, 45-85 % of the way to each end
    band = np.abs(t) < 0.6

    def top(sg):
        sel = band & (s * sg > 0.45) & (s * sg < 0.85)
        bins = np.floor((s[sel] * sg - 0.45) / 0.05).astype(int)
        return float(np.mean([y[sel][bins == k].max() for k in np.unique(bins)]))

    return end_hi, {sg: top(sg) for sg in (1, -1)}


def bed_head(piece):
    pts, _ = surface_samples(piece)
    best = None
    for a in (0, 2):
        end_hi, top_h = _bed_axis(pts, a)
        score = abs(top_h[1] - top_h[-1]) + abs(end_hi[1] - end_hi[-1])
        if best is None or score > best[0]:
            best = (score, a, end_hi, top_h)
    _, a, end_hi, top_h = best
    head_by_board = 1 if end_hi[1] > end_hi[-1] + 0.02 else (-1 if end_hi[-1] > end_hi[1] + 0.02 else 0)
    head_by_pillows = 1 if top_h[1] > top_h[-1] + 0.02 else (-1 if top_h[-1] > top_h[1] + 0.02 else 0)
    if head_by_pillows == 0 or (head_by_board != 0 and head_by_board != head_by_pillows):
        raise ValueError(f"bed orientation unclear: ends {end_hi}, tops {top_h}")
    head = _side(a, head_by_pillows)
    return {
        "head_end": head,
        "head_end_evidence": {
            "end_max_height_m": {_side(a, 1): round(end_hi[1], 3), _side(a, -1): round(end_hi[-1], 3)},
            "pillow_zone_top_m": {_side(a, 1): round(top_h[1], 3), _side(a, -1): round(top_h[-1], 3)},
            "headboard": head_by_board == head_by_pillows,
        },
    }


def backrest(piece, grid=20):
    pts, _ = surface_samples(piece)
    lo, hi, c, half = _frame(pts)
    h = hi[1] - lo[1]
    # 1) a height map: the lowest of the four outer bands is the open front
    ix = np.clip(((pts[:, 0] - lo[0]) / (hi[0] - lo[0]) * grid).astype(int), 0, grid - 1)
    iz = np.clip(((pts[:, 2] - lo[2]) / (hi[2] - lo[2]) * grid).astype(int), 0, grid - 1)
    hm = np.zeros((grid, grid))
    np.maximum.at(hm, (ix, iz), pts[:, 1] - lo[1])
    occ = np.zeros((grid, grid), dtype=bool)
    occ[ix, iz] = True
    k = max(1, grid // 5)
    bands = {"+x": hm[-k:, :], "-x": hm[:k, :], "+z": hm[:, -k:], "-z": hm[:, :k]}
    occs = {"+x": occ[-k:, :], "-x": occ[:k, :], "+z": occ[:, -k:], "-z": occ[:, :k]}
    band_h = {s: float(bands[s][occs[s]].mean()) if occs[s].any() else 0.0 for s in bands}
    front = min(band_h, key=lambda s: band_h[s])
    back = OPPOSITE[front]
    # 2) where the top quarter of the piece lies
    top = pts[pts[:, 1] > lo[1] + 0.75 * h]
    off = {"x": float((top[:, 0].mean() - c[0]) / half[0]), "z": float((top[:, 2].mean() - c[2]) / half[2])}
    evidence = {"outer_band_mean_height_m": {s: round(v, 3) for s, v in sorted(band_h.items())},
                "top_quarter_offset": {s: round(v, 3) for s, v in off.items()}}
    if band_h[back] < band_h[front] + 0.1 * h:
        return {"backrest_side": None, "faces": None, "backrest_evidence": evidence}
    o = off[back[1]]
    if abs(o) > 0.25 and (o > 0) != (back[0] == "+"):
        raise ValueError(f"backrest unclear: {evidence}")
    return {"backrest_side": back, "faces": front, "backrest_evidence": evidence}


def measure(piece, category):
    if category == "bed":
        return bed_head(piece)
    if category in SEATS:
        return backrest(piece)
    return {}
