#!/usr/bin/env python3
"""Builds assets/rooms/ from assets/furniture/ and rooms.json: closed box rooms (floor, four
walls, ceiling) furnished with the pieces, as GLB or as OBJ + MTL (+ textures), in metres or
centimetres, y-up or z-up, plus manifest.json with every placed piece's pose and world box.

    python tools/furniture/build_rooms.py [--furniture assets/furniture] [--out assets/rooms]

Layout conventions (rooms.json): the room's inside spans x in [0, W] and z in [0, D] in the y-up
metric frame, the floor's top is y = 0 and the ceiling is at y = H. A z-up file stores the point
(x, y, z) of that frame as (x, -z, y), so that reading it back with z-up -> y-up as
(x, y, z) -> (x, z, -y) gives the frame again; a centimetre file stores 100 times the metres.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.dont_write_bytecode = True  # no __pycache__ in the repository

from meshio import GlbWriter, Material, Prim, read_glb_file  # noqa: E402
from orient import surface_samples  # noqa: E402

SIDES = {"+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0]),
         "+z": np.array([0, 0, 1.0]), "-z": np.array([0, 0, -1.0])}


def rot_y(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def heading(d):
    """The yaw that turns +z into the horizontal direction d."""
    return math.atan2(d[0], d[2])


def clean_yaw(y):
    y = math.remainder(y, 2 * math.pi)
    r = round(y, 12)
    return 0.0 if r == 0 else r  # no -0.0


def matrix(yaw, t):
    m = np.eye(4)
    m[:3, :3] = rot_y(yaw)
    m[:3, 3] = t
    return m


# --------------------------------------------------------------------------------------------
# structural parts


def quad(p0, p1, p2, p3, normal):
    pos = np.array([p0, p1, p2, p3], dtype=np.float64)
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    n = np.cross(pos[1] - pos[0], pos[2] - pos[0])
    if n @ np.asarray(normal) < 0:
        idx = idx[:, [0, 2, 1]]
    nrm = np.tile(np.asarray(normal, dtype=np.float64), (4, 1))
    return pos, nrm, idx


def box(lo, hi):
    """A closed box with outward normals, 24 vertices (flat shaded)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ps, ns, ids = [], [], []
    for ax in range(3):
        for sg in (-1, 1):
            n = np.zeros(3)
            n[ax] = sg
            a, b = [k for k in range(3) if k != ax]
            c = np.where(n > 0, hi, lo)[ax]
            corners = []
            for u, v in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.zeros(3)
                p[ax] = c
                p[a] = (lo[a], hi[a])[u]
                p[b] = (lo[b], hi[b])[v]
                corners.append(p)
            pos, nrm, idx = quad(*corners, n)
            ids.append(idx + 4 * len(ps))
            ps.append(pos)
            ns.append(nrm)
    return np.concatenate(ps), np.concatenate(ns), np.concatenate(ids)


def structure(room):
    """The room's own parts: (node name, mesh name, material, pos, nrm, idx)."""
    W, D = room["size"]
    H = room["height"]
    t = room.get("wall_thickness", 0.1)
    rn = room.get("prefix", "room_1")
    mats = {"floor": Material(room.get("floor_material", "Floor"), [0.45, 0.33, 0.22, 1.0], 0.0, 0.7),
            "wall": Material(room.get("wall_material", "Wall"), [0.82, 0.80, 0.76, 1.0], 0.0, 0.9),
            "ceiling": Material(room.get("ceiling_material", "Ceiling"), [0.92, 0.92, 0.90, 1.0], 0.0, 0.9)}
    parts = []
    boxed = room["walls"] == "box"
    e = t if boxed else 0.0
    parts.append((f"{rn}_floor", f"{rn}_floor", "floor",
                  *quad([-e, 0, -e], [W + e, 0, -e], [W + e, 0, D + e], [-e, 0, D + e], [0, 1, 0])))
    if boxed:
        walls = [([-t, 0, -t], [W + t, H, 0]), ([W, 0, 0], [W + t, H, D]),
                 ([-t, 0, D], [W + t, H, D + t]), ([-t, 0, 0], [0, H, D])]
        for i, (lo, hi) in enumerate(walls, 1):
            parts.append((f"{rn}_wall_{i}", f"{rn}_wall_{i}", "wall", *box(lo, hi)))
    else:
        walls = [([0, 0, 0], [W, 0, 0], [W, H, 0], [0, H, 0], [0, 0, 1]),
                 ([W, 0, 0], [W, 0, D], [W, H, D], [W, H, 0], [-1, 0, 0]),
                 ([W, 0, D], [0, 0, D], [0, H, D], [W, H, D], [0, 0, -1]),
                 ([0, 0, D], [0, 0, 0], [0, H, 0], [0, H, D], [1, 0, 0])]
        for i, w in enumerate(walls, 1):
            parts.append((f"{rn}_wall_{i}", f"{rn}_wall_{i}", "wall", *quad(*w)))
    cn, cm = room.get("ceiling_name", [f"{rn}_ceiling", f"{rn}_ceiling"])
    parts.append((cn, cm, "ceiling",
                  *quad([-e, H, -e], [-e, H, D + e], [W + e, H, D + e], [W + e, H, -e], [0, -1, 0])))
    return parts, mats


# --------------------------------------------------------------------------------------------
# placing pieces


class Placed:
    def __init__(self, spec, info, piece, yaw, t):
        self.spec, self.info, self.piece = spec, info, piece
        self.yaw, self.t = clean_yaw(yaw), np.asarray(t, dtype=np.float64)
        self.world = piece.transformed(matrix(self.yaw, self.t))
        self.lo, self.hi = self.world.bounds()


def local_bounds(piece, yaw):
    v = piece.all_positions() @ rot_y(yaw).T
    return v.min(0), v.max(0)


def back_side(info):
    if info["category"] == "bed":
        return info["head_end"]
    if info.get("backrest_side"):
        return info["backrest_side"]
    if info.get("front"):
        return {"+x": "-x", "-x": "+x", "+z": "-z", "-z": "+z"}[info["front"]]
    return "-z"


def front_side(info):
    if info.get("faces"):
        return info["faces"]
    if info.get("front"):
        return info["front"]
    return "+z"


def support_lift(piece_world, support_world, cell=0.03, clearance=0.004):
    """How far to raise piece_world so that it rests on support_world: over each cell of the
    piece's footprint, its lowest point must clear the support's highest."""
    pp, _ = surface_samples(piece_world, 0.01)
    sp, _ = surface_samples(support_world, 0.01)
    key = lambda p: (np.floor(p[:, 0] / cell).astype(np.int64) * 100003 + np.floor(p[:, 2] / cell).astype(np.int64))
    kp, ks = key(pp), key(sp)
    low = {}
    for k, y in zip(kp, pp[:, 1]):
        if y < low.get(k, np.inf):
            low[k] = y
    high = {}
    for k, y in zip(ks, sp[:, 1]):
        if k in low and y > high.get(k, -np.inf):
            high[k] = y
    if not high:
        raise ValueError("the piece is not over its support")
    return max(high[k] - low[k] for k in high) + clearance


def place_all(room, furniture, pieces):
    W, D = room["size"]
    placed = []
    for spec in room["pieces"]:
        info = furniture[spec["piece"]]
        piece = pieces[spec["piece"]]
        if "wall" in spec:
            wall = spec["wall"]
            yaw = heading(SIDES[wall]) - heading(SIDES[spec.get("back", back_side(info))])
            yaw += math.radians(spec.get("yaw_extra_deg", 0.0))
            lo, hi = local_bounds(piece, yaw)
            g = spec.get("gap", 0.02)
            t = np.zeros(3)
            along = 0 if wall in ("-z", "+z") else 2
            across = 2 - along
            t[along] = spec["at"] - (lo[along] + hi[along]) / 2
            if wall[0] == "-":
                t[across] = g - lo[across]
            else:
                t[across] = (W if across == 0 else D) - g - hi[across]
            if "offset" in spec:  # shift away from the wall
                t[across] += spec["offset"] * (1 if wall[0] == "-" else -1)
        else:
            if "yaw_deg" in spec:
                yaw = math.radians(spec["yaw_deg"])
            else:  # turn the piece's front toward a point
                tx, tz = spec["face"]
                d = np.array([tx - spec["x"], 0, tz - spec["z"]])
                yaw = heading(d) - heading(SIDES[front_side(info)])
            lo, hi = local_bounds(piece, yaw)
            t = np.array([spec["x"], 0.0, spec["z"]])
        if "on" in spec:
            sup = next(p for p in placed if p.spec.get("name", p.spec["piece"]) == spec["on"])
            trial = piece.transformed(matrix(yaw, t))
            t[1] = support_lift(trial, sup.world)
        placed.append(Placed(spec, info, piece, yaw, t))
    return placed


# --------------------------------------------------------------------------------------------
# writing


class Names:
    """Blender-style unique names: the second 'Chair_1' is 'Chair_1.001'."""

    def __init__(self):
        self.count = {}

    def __call__(self, name):
        n = self.count.get(name, 0)
        self.count[name] = n + 1
        return name if n == 0 else f"{name}.{n:03d}"


def write_glb(room, parts, mats, placed, path):
    w = GlbWriter()
    names = Names()
    mat_idx = {k: w.add_material(m, {}) for k, m in mats.items()}
    struct_names = []
    for nn, mn, kind, pos, nrm, idx in parts:
        pr = Prim(0, pos, nrm, None, idx)
        mesh = w.add_mesh(mn, [pr], {0: mat_idx[kind]})
        struct_names.append(names(nn))
        w.add_node(struct_names[-1], mesh)
    cache = {}
    node_names = []
    for p in placed:
        nn = [names(n.name) for n in p.piece.nodes]
        q = [0.0, math.sin(p.yaw / 2), 0.0, math.cos(p.yaw / 2)]
        w.add_piece(p.piece, translation=[round(float(x), 6) for x in p.t], rotation=q, names=nn, cache=cache)
        node_names.append(nn)
    w.write(path)
    return struct_names, node_names


def to_file_frame(v, room, normal=False):
    out = v.copy()
    if room["up"] == "z":
        out = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    if room["units"] == "cm" and not normal:
        out = out * 100.0
    return np.round(out, 5) + 0.0  # no "-0.00000"


def _safe(s):
    return re.sub(r"[^A-Za-z0-9_.-]", "_", s)


def write_obj(room, parts, mats, placed, path: Path):
    stem = path.stem
    lines = [f"# {stem}: posa development room ({room['units']}, {room['up']}-up), tools/furniture/build_rooms.py",
             f"mtllib {stem}.mtl"]
    mtl = [f"# materials of {stem}.obj"]
    names = Names()
    mat_names = {}  # (id(piece) or 'room', material index/kind) -> name in the MTL
    used_mtl = Names()
    tex_files = {}  # image bytes -> file name
    counts = [0, 0, 0]  # v, vt, vn

    def material(key, m: Material, images):
        if key in mat_names:
            return mat_names[key]
        nm = used_mtl(m.name or "material")
        mat_names[key] = nm
        r, g, b, a = m.base_color
        mtl.extend(["", f"newmtl {nm}", f"Kd {r:.6f} {g:.6f} {b:.6f}", "Ka 0 0 0", "Ks 0.1 0.1 0.1",
                    f"d {a:.6f}", "illum 2"])
        if "baseColorTexture" in m.textures and images:
            im = images[m.textures["baseColorTexture"]]
            if im.data not in tex_files:
                ext = ".png" if im.mime == "image/png" else ".jpg"
                base = _safe(im.name.rsplit(".", 1)[0] if im.name.endswith((".png", ".jpg")) else im.name) or "texture"
                fn = f"{stem}_{base}{ext}"
                k = 1
                while fn in tex_files.values():
                    fn = f"{stem}_{base}_{k}{ext}"
                    k += 1
                tex_files[im.data] = fn
                (path.parent / fn).write_bytes(im.data)
            mtl.append(f"map_Kd {tex_files[im.data]}")
        return nm

    def emit(name, prims_world):
        lines.append(f"o {name}")
        for mname, pos, nrm, uv, idx in prims_world:
            v = to_file_frame(pos, room)
            n = to_file_frame(nrm, room, normal=True) if nrm is not None else None
            base_v, base_t, base_n = counts
            lines.extend(f"v {a:.5f} {b:.5f} {c:.5f}" for a, b, c in v)
            if uv is not None:
                # OBJ's texture origin is the bottom left, glTF's the top left
                lines.extend(f"vt {a:.6f} {1.0 - b:.6f}" for a, b in uv)
            if n is not None:
                lines.extend(f"vn {a:.5f} {b:.5f} {c:.5f}" for a, b, c in n)
            lines.append(f"usemtl {mname}")
            for tri in idx + 1:
                if uv is not None and n is not None:
                    lines.append("f " + " ".join(f"{base_v + i}/{base_t + i}/{base_n + i}" for i in tri))
                elif n is not None:
                    lines.append("f " + " ".join(f"{base_v + i}//{base_n + i}" for i in tri))
                else:
                    lines.append("f " + " ".join(f"{base_v + i}" for i in tri))
            counts[0] += len(v)
            counts[1] += len(uv) if uv is not None else 0
            counts[2] += len(n) if n is not None else 0

    struct_names = []
    for nn, mn, kind, pos, nrm, idx in parts:
        struct_names.append(names(nn))
        emit(struct_names[-1], [(material(("room", kind), mats[kind], None), pos, nrm, None, idx)])
    node_names = []
    for p in placed:
        nn = []
        for src_node, node in zip(p.piece.nodes, p.world.nodes):
            prims = []
            for pr in node.prims:
                m = p.piece.materials[pr.material] if pr.material >= 0 else Material("default")
                prims.append((material((p.spec["piece"], pr.material), m, p.piece.images), pr.pos, pr.nrm, pr.uv, pr.idx))
            name = names(src_node.name)
            nn.append(name)
            emit(name, prims)
        node_names.append(nn)
    path.write_text("\n".join(lines) + "\n")
    (path.parent / f"{stem}.mtl").write_text("\n".join(mtl) + "\n")
    return struct_names, node_names, sorted(tex_files.values())


def r(v, k=4):
    return [round(float(x), k) + 0.0 for x in v]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    root = HERE.parent.parent
    ap.add_argument("--furniture", default=str(root / "assets" / "furniture"))
    ap.add_argument("--out", default=str(root / "assets" / "rooms"))
    ap.add_argument("--rooms", default=str(HERE / "rooms.json"))
    args = ap.parse_args(argv)
    fdir = Path(args.furniture)
    fman = json.loads((fdir / "manifest.json").read_text())
    furniture = {p["id"]: p for p in fman["pieces"]}
    cfg = json.loads(Path(args.rooms).read_text())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pieces = {}
    rooms_out = []
    for room in cfg["rooms"]:
        for spec in room["pieces"]:
            if spec["piece"] not in pieces:
                pieces[spec["piece"]] = read_glb_file(fdir / furniture[spec["piece"]]["file"])
        parts, mats = structure(room)
        placed = place_all(room, furniture, pieces)
        fname = room["id"] + (".glb" if room["format"] == "glb" else ".obj")
        files = [fname]
        if room["format"] == "glb":
            struct_names, node_names = write_glb(room, parts, mats, placed, out / fname)
        else:
            struct_names, node_names, tex = write_obj(room, parts, mats, placed, out / fname)
            files += [room["id"] + ".mtl"] + tex
        W, D = room["size"]
        entry = {
            "id": room["id"], "files": files, "format": room["format"], "units": room["units"],
            "up": room["up"], "size_m": [W, D, room["height"]],
            "interior_m": {"x": [0, W], "y": [0, room["height"]], "z": [0, D]},
            "walls": ("closed boxes %.2f m thick outside the interior" % room.get("wall_thickness", 0.1))
                     if room["walls"] == "box" else "single-sided planes facing inward",
            "structure": {"floor": struct_names[0], "walls": struct_names[1:5],
                          "ceiling": {"node": struct_names[5], "mesh": parts[5][1]}},
            "note": room.get("note", ""),
            "pieces": [],
        }
        for p, nn in zip(placed, node_names):
            R = rot_y(p.yaw)
            e = {"piece": p.spec["piece"], "category": p.info["category"], "nodes": nn,
                 "position_m": r([p.t[0], p.t[2]]), "y_m": round(float(p.t[1]), 4),
                 "yaw_rad": round(p.yaw, 6), "bbox_min_m": r(p.lo), "bbox_max_m": r(p.hi)}
            if "name" in p.spec:
                e["name"] = p.spec["name"]
            if "on" in p.spec:
                e["rests_on"] = p.spec["on"]
            if p.info["category"] == "bed":
                e["pillow_dir"] = r(R @ SIDES[p.info["head_end"]], 6)
            if p.info.get("faces"):
                e["faces_dir"] = r(R @ SIDES[p.info["faces"]], 6)
            entry["pieces"].append(e)
        rooms_out.append(entry)
        print(f"{room['id']:12s} {', '.join(files[:2])}: {len(placed)} pieces")
    doc = {"about": "Development rooms assembled from assets/furniture (tools/furniture/build_rooms.py, "
                    "layouts in tools/furniture/rooms.json). Positions, boxes and directions are in the y-up "
                    "metric frame: undo the file's centimetres (x 0.01) and z-up ((x, y, z) -> (x, z, -y)) "
                    "first. position_m is (x, z) of the piece's origin, the centre of its box in its own frame; "
                    "yaw_rad turns the piece about +y (x' = x cos + z sin, z' = -x sin + z cos). pillow_dir is "
                    "the world direction from a bed's centre toward its pillows and headboard; faces_dir the "
                    "direction a person seated on the piece looks.",
           "rooms": rooms_out}
    (out / "manifest.json").write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
