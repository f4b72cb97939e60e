"""Check pictures drawn with matplotlib: flat-shaded triangles sorted back to front, coloured
by material colour times the texture sampled at each triangle's centre."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from PIL import Image  # noqa: E402


def soup(piece, pieces_world=None):
    """Triangles (t, 3, 3) and their linear RGB colours (t, 3) of a meshio.Piece."""
    imgs = {}
    tris, cols = [], []
    for n in piece.nodes:
        for p in n.prims:
            t = p.pos[p.idx]
            m = piece.materials[p.material] if p.material >= 0 else None
            base = np.array(m.base_color[:3] if m else [0.8, 0.8, 0.8])
            c = np.tile(base, (len(t), 1))
            if m is not None and "baseColorTexture" in m.textures and p.uv is not None:
                k = m.textures["baseColorTexture"]
                if k not in imgs:
                    im = Image.open(io.BytesIO(piece.images[k].data)).convert("RGB")
                    imgs[k] = (np.asarray(im, dtype=np.float64) / 255.0) ** 2.2
                a = imgs[k]
                uv = p.uv[p.idx].mean(1)
                u = np.mod(uv[:, 0], 1.0)
                v = np.mod(uv[:, 1], 1.0)
                px = a[(v * (a.shape[0] - 1)).astype(int), (u * (a.shape[1] - 1)).astype(int)]
                c = c * px
            tris.append(t)
            cols.append(c)
    return np.concatenate(tris), np.concatenate(cols)


def _look(eye, target):
    f = target - eye
    f /= np.linalg.norm(f)
    up = np.array([0.0, 1.0, 0.0])
    if abs(f @ up) > 0.99:
        up = np.array([0.0, 0.0, -1.0])
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return r, u, f


def draw(ax, tris, cols, eye=None, target=None, ortho_dir=None, title="", size=420, fov=1.0):
    """Z-buffered, flat-shaded picture into a matplotlib axes: perspective from eye to target,
    or orthographic looking along ortho_dir. Returns the image (h, w, 3)."""
    if ortho_dir is not None:
        f = np.asarray(ortho_dir, dtype=np.float64)
        f /= np.linalg.norm(f)
        r, u, f = _look(-f, np.zeros(3))
        x = tris @ r
        y = tris @ u
        z = tris @ f
        lo = np.array([x.min(), y.min()])
        hi = np.array([x.max(), y.max()])
    else:
        eye = np.asarray(eye, dtype=np.float64)
        r, u, f = _look(eye, np.asarray(target, dtype=np.float64))
        rel = tris - eye
        z = rel @ f
        keep = (z > 0.05).all(1)
        rel, z, tris, cols = rel[keep], z[keep], tris[keep], cols[keep]
        x = (rel @ r) / z
        y = (rel @ u) / z
        lo = np.array([max(x.min(), -fov), max(y.min(), -fov)])
        hi = np.array([min(x.max(), fov), min(y.max(), fov)])
    span = max(hi - lo) * 1.04
    mid = (hi + lo) / 2
    w = h = size
    px = (x - mid[0]) / span * w + w / 2
    py = h / 2 - (y - mid[1]) / span * h
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    nrm = np.cross(e1, e2)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    light = np.array([0.3, 0.8, 0.5])
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.abs(nrm @ light)
    srgb = np.clip(cols * shade[:, None], 0, 1) ** (1 / 2.2)
    img = np.ones((h, w, 3))
    zb = np.full((h, w), np.inf)
    for k in range(len(px)):
        ax_, ay_ = px[k], py[k]
        x0 = max(int(np.floor(ax_.min())), 0)
        x1 = min(int(np.ceil(ax_.max())), w - 1)
        y0 = max(int(np.floor(ay_.min())), 0)
        y1 = min(int(np.ceil(ay_.max())), h - 1)
        if x1 < x0 or y1 < y0:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        (xa, xb, xc), (ya, yb, yc) = ax_, ay_
        den = (yb - yc) * (xa - xc) + (xc - xb) * (ya - yc)
        if abs(den) < 1e-12:
            continue
        l1 = ((yb - yc) * (gx - xc) + (xc - xb) * (gy - yc)) / den
        l2 = ((yc - ya) * (gx - xc) + (xa - xc) * (gy - yc)) / den
        l3 = 1 - l1 - l2
        inside = (l1 >= -1e-6) & (l2 >= -1e-6) & (l3 >= -1e-6)
        if not inside.any():
            continue
        d = l1 * z[k, 0] + l2 * z[k, 1] + l3 * z[k, 2]
        sub = zb[y0:y1 + 1, x0:x1 + 1]
        win = inside & (d < sub)
        sub[win] = d[win]
        img[y0:y1 + 1, x0:x1 + 1][win] = srgb[k]
    ax.imshow(img, interpolation="nearest")
    ax.set_title(title, fontsize=7)
    ax.set_xticks([])
    ax.set_yticks([])
    return img
