#!/usr/bin/env python3
"""Checks assets/furniture and assets/rooms, and draws check pictures of the rooms.

    python tools/furniture/check.py [--preview DIR]

Every room file is read back (GLB by this tool's reader and by trimesh, OBJ by a small reader
here and by trimesh), turned into the y-up metric frame, and checked: the floor is at y = 0 (the
z-up room's floor at z = 0 in the file), the centimetre room is 100 times larger in the file,
each piece stands on the floor (within 1 mm) or rests on the piece it names, stays inside the
walls, overlaps no other piece's box, has the box the manifest says, and beds and seats point
where the manifest says. Prints what it finds and exits non-zero on a failure.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.dont_write_bytecode = True  # no __pycache__ in the repository

from meshio import ImageData, Material, Node, Piece, Prim, read_glb_file, weld  # noqa: E402
from orient import backrest, bed_head  # noqa: E402
from build_rooms import SIDES, rot_y, support_lift  # noqa: E402

TOL = 1e-3
failures = []


def fail(msg):
    failures.append(msg)
    print("FAIL", msg)


def read_obj(path: Path) -> Piece:
    """OBJ + MTL into a Piece: one node per 'o', one primitive per 'usemtl' run."""
    mats, images, mat_index = [], [], {}
    mtl_path = None
    v, vt, vn = [], [], []
    nodes = []
    cur = None
    faces = []  # for the current (node, material)

    def flush():
        if cur is None or not faces:
            return
        corners = np.array(faces, dtype=np.int64).reshape(-1, 3)  # (3k, [v, vt, vn])
        pos = np.array(v)[corners[:, 0]]
        uv = np.array(vt)[corners[:, 1]] if (corners[:, 1] >= 0).all() and vt else None
        if uv is not None:
            uv = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
        nrm = np.array(vn)[corners[:, 2]] if (corners[:, 2] >= 0).all() and vn else None
        idx = np.arange(len(pos)).reshape(-1, 3)
        pos, nrm, uv, idx = weld(pos, nrm, uv, idx)
        cur[1].prims.append(Prim(cur[2], pos, nrm, uv, idx))
        faces.clear()

    for line in path.read_text().splitlines():
        if not line or line[0] == "#":
            continue
        t = line.split()
        if t[0] == "v":
            v.append([float(x) for x in t[1:4]])
        elif t[0] == "vt":
            vt.append([float(x) for x in t[1:3]])
        elif t[0] == "vn":
            vn.append([float(x) for x in t[1:4]])
        elif t[0] == "mtllib":
            mtl_path = path.parent / " ".join(t[1:])
            m = None
            for ml in mtl_path.read_text().splitlines():
                mt = ml.split()
                if not mt or mt[0].startswith("#"):
                    continue
                if mt[0] == "newmtl":
                    m = Material(mt[1])
                    mat_index[mt[1]] = len(mats)
                    mats.append(m)
                elif mt[0] == "Kd":
                    m.base_color = [float(x) for x in mt[1:4]] + [1.0]
                elif mt[0] == "map_Kd":
                    data = (path.parent / mt[1]).read_bytes()
                    images.append(ImageData(mt[1], "image/png" if mt[1].endswith(".png") else "image/jpeg", data))
                    m.textures["baseColorTexture"] = len(images) - 1
        elif t[0] == "o":
            flush()
            node = Node(" ".join(t[1:]), " ".join(t[1:]), [])
            nodes.append(node)
            cur = [node.name, node, -1]
        elif t[0] == "usemtl":
            flush()
            cur[2] = mat_index.get(t[1], -1)
        elif t[0] == "f":
            cs = []
            for c in t[1:]:
                p = (c.split("/") + ["", ""])[:3]
                cs.append([int(p[0]) - 1, int(p[1]) - 1 if p[1] else -1, int(p[2]) - 1 if p[2] else -1])
            for a in range(1, len(cs) - 1):
                faces.extend([cs[0], cs[a], cs[a + 1]])
    flush()
    return Piece(nodes, mats, images)


def to_world(piece: Piece, units, up) -> Piece:
    m = np.eye(4)
    if up == "z":  # (x, y, z) -> (x, z, -y)
        m[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])
    if units == "cm":
        m[:3, :3] *= 0.01
    return piece.transformed(m)


def sub_piece(piece, names):
    nodes = [n for n in piece.nodes if n.name in names]
    return Piece(nodes, piece.materials, piece.images)


def box_gap(a_lo, a_hi, b_lo, b_hi):
    """Horizontal clearance between two boxes (negative: overlapping by that much in both)."""
    dx = max(b_lo[0] - a_hi[0], a_lo[0] - b_hi[0])
    dz = max(b_lo[2] - a_hi[2], a_lo[2] - b_hi[2])
    return max(dx, dz)


def check_furniture(fdir: Path):
    man = json.loads((fdir / "manifest.json").read_text())
    cats = {}
    total = 0
    for p in man["pieces"]:
        piece = read_glb_file(fdir / p["file"])
        lo, hi = piece.bounds()
        if abs(lo[1]) > TOL or abs(lo[0] + hi[0]) > 2 * TOL or abs(lo[2] + hi[2]) > 2 * TOL:
            fail(f"{p['id']}: not standing centred on y = 0 ({lo}, {hi})")
        if piece.triangles() != p["triangles"]:
            fail(f"{p['id']}: {piece.triangles()} triangles, manifest says {p['triangles']}")
        tex = any("baseColorTexture" in m.textures for m in piece.materials)
        if tex != p["textured"]:
            fail(f"{p['id']}: textured {tex}, manifest says {p['textured']}")
        for im in piece.images:
            from PIL import Image
            w, h = Image.open(io.BytesIO(im.data)).size
            if max(w, h) > 512:
                fail(f"{p['id']}: texture {im.name} is {w}x{h}")
        cats.setdefault(p["category"], []).append(p["id"])
        total += 1
    need = ["bed", "sofa", "armchair", "dining_chair", "office_chair", "stool", "bench", "desk", "table",
            "coffee_table", "toilet", "bathtub", "counter", "cabinet", "nightstand", "pillow"]
    for c in need:
        if c not in cats:
            fail(f"furniture: no {c}")
    srcs = {p["source_repo"] for p in man["pieces"]}
    print(f"furniture: {total} pieces from {len(srcs)} sources; " + ", ".join(f"{k} {len(v)}" for k, v in sorted(cats.items())))
    return {p["id"]: p for p in man["pieces"]}


def check_rooms(rdir: Path, furniture, preview: Path | None):
    man = json.loads((rdir / "manifest.json").read_text())
    used = {}
    for room in man["rooms"]:
        f = rdir / room["files"][0]
        raw = read_glb_file(f) if room["format"] == "glb" else read_obj(f)
        # an independent reader
        import trimesh
        tm = trimesh.load(str(f), force="scene")
        if len(tm.geometry) == 0:
            fail(f"{room['id']}: trimesh reads no geometry")
        world = to_world(raw, room["units"], room["up"])
        W, D, H = room["size_m"]
        names = {n.name for n in raw.nodes}
        floor = sub_piece(raw, {room["structure"]["floor"]})
        flo, fhi = floor.bounds()
        up_ax = 2 if room["up"] == "z" else 1
        if abs(flo[up_ax]) > TOL or abs(fhi[up_ax]) > TOL:
            fail(f"{room['id']}: the floor is not level at 0 along the file's up axis")
        rlo, rhi = raw.bounds()
        scale = 100.0 if room["units"] == "cm" else 1.0
        ext = rhi - rlo
        ext_up = ext[up_ax]
        if abs(ext_up - H * scale) > 1e-3 * scale:
            fail(f"{room['id']}: height in file units {ext_up}, want {H * scale}")
        wlo, whi = world.bounds()
        t = 0.1 + TOL
        if (wlo < np.array([-t, -TOL, -t])).any() or (whi > np.array([W + t, H + TOL, D + t])).any():
            fail(f"{room['id']}: geometry outside the walls: {wlo} {whi}")
        ceiling = sub_piece(world, {room["structure"]["ceiling"]["node"]})
        clo, chi = ceiling.bounds()
        if abs(clo[1] - H) > TOL or abs(chi[1] - H) > TOL:
            fail(f"{room['id']}: ceiling not at y = {H}")
        cn = ceiling.nodes[0].prims[0].nrm
        if cn is not None and not (cn[:, 1] < -0.99).all():
            fail(f"{room['id']}: ceiling does not face down")
        placed = []
        for e in room["pieces"]:
            for n in e["nodes"]:
                if n not in names:
                    fail(f"{room['id']}: no part {n}")
            pw = sub_piece(world, set(e["nodes"]))
            lo, hi = pw.bounds()
            if np.abs(lo - np.array(e["bbox_min_m"])).max() > TOL or np.abs(hi - np.array(e["bbox_max_m"])).max() > TOL:
                fail(f"{room['id']}: {e['piece']} box {lo} {hi} differs from the manifest")
            if "rests_on" not in e and abs(lo[1]) > TOL:
                fail(f"{room['id']}: {e['piece']} floats or sinks: min y {lo[1]:.4f}")
            if (lo < np.array([-TOL, -TOL, -TOL])).any() or (hi > np.array([W + TOL, H + TOL, D + TOL])).any():
                fail(f"{room['id']}: {e['piece']} pokes out of the room: {lo} {hi}")
            info = furniture[e["piece"]]
            yaw = e["yaw_rad"]
            # undo the yaw about the piece's origin and measure it afresh
            c = np.array([e["position_m"][0], e["y_m"], e["position_m"][1]])
            m = np.eye(4)
            m[:3, :3] = rot_y(-yaw)
            m[:3, 3] = -rot_y(-yaw) @ c
            local = pw.transformed(m)
            if info["category"] == "bed":
                got = bed_head(local)["head_end"]
                want = rot_y(yaw) @ SIDES[got]
                if np.abs(want - np.array(e["pillow_dir"])).max() > 1e-4:
                    fail(f"{room['id']}: bed {e['piece']} pillows toward {want}, manifest {e['pillow_dir']}")
            if info.get("faces"):
                got = backrest(local)["faces"]
                want = rot_y(yaw) @ SIDES[got]
                if np.abs(want - np.array(e["faces_dir"])).max() > 1e-4:
                    fail(f"{room['id']}: seat {e['piece']} faces {want}, manifest {e['faces_dir']}")
            placed.append((e, pw, lo, hi))
            used.setdefault(e["piece"], set()).add(room["id"])
        # pairs
        gaps = []
        for i in range(len(placed)):
            for j in range(i + 1, len(placed)):
                ei, pi, li, hi_ = placed[i]
                ej, pj, lj, hj = placed[j]
                g = box_gap(li, hi_, lj, hj)
                vert = max(lj[1] - hi_[1], li[1] - hj[1])
                on = lambda a, b: a.get("rests_on") is not None and a["rests_on"] in (b["piece"], b.get("name"))
                if (on(ej, ei) or on(ei, ej)) and g < 0 and vert < 0:
                    top, bottom = (pj, pi) if on(ej, ei) else (pi, pj)
                    lift = support_lift(top, bottom, clearance=0.0)
                    if lift > 2e-3:
                        fail(f"{room['id']}: {ej['piece']} sinks {lift:.4f} m into {ei['piece']}")
                    continue
                if g < -TOL and vert < -TOL:
                    fail(f"{room['id']}: {ei['piece']} and {ej['piece']} overlap")
                gaps.append((g, ei["piece"], ej["piece"]))
        gaps.sort()
        near = ", ".join(f"{a}/{b} {g:.2f}" for g, a, b in gaps[:3])
        print(f"{room['id']:12s} {room['files'][0]:16s} {room['units']} {room['up']}-up, file extent "
              f"{np.round(ext, 2)}, {len(placed)} pieces, {world.triangles()} triangles; closest boxes: {near}")
        if preview is not None:
            draw_room(room, world, preview)
    guest = {p for p, rs in used.items() if "guest_room" in rs}
    shared = {p for p in guest if len(used[p]) > 1}
    if shared:
        fail(f"guest_room shares pieces with other rooms: {sorted(shared)}")


def draw_room(room, world, out: Path):
    from render import draw, soup
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    W, D, H = room["size_m"]
    ceil = room["structure"]["ceiling"]["node"]
    no_ceiling = Piece([n for n in world.nodes if n.name != ceil], world.materials, world.images)
    # the perspective looks from above the corner (W, D) toward (0, 0); drop the two walls near it
    near = set()
    for n in no_ceiling.nodes:
        if n.name in room["structure"]["walls"]:
            v = np.concatenate([p.pos for p in n.prims])
            if v[:, 0].min() >= W - 1e-6 or v[:, 2].min() >= D - 1e-6:
                near.add(n.name)
    open_view = Piece([n for n in no_ceiling.nodes if n.name not in near], world.materials, world.images)
    fig, ax = plt.subplots(1, 2, figsize=(16, 8))
    t, c = soup(no_ceiling)
    draw(ax[0], t, c, ortho_dir=[0, -1, 0], title=f"{room['id']} from above (+x right, +z down)", size=700)
    t, c = soup(open_view)
    eye = np.array([W + 1.2, H + 2.2, D + 1.2])
    draw(ax[1], t, c, eye=eye, target=np.array([W * 0.45, 0.3, D * 0.45]),
         title=f"{room['id']} from above the (+x, +z) corner", size=700, fov=1.2)
    plt.tight_layout()
    plt.savefig(out / f"{room['id']}.png", dpi=70)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    root = HERE.parent.parent
    ap.add_argument("--furniture", default=str(root / "assets" / "furniture"))
    ap.add_argument("--rooms", default=str(root / "assets" / "rooms"))
    ap.add_argument("--preview", help="a folder for check pictures (not in the repository)")
    args = ap.parse_args(argv)
    furniture = check_furniture(Path(args.furniture))
    check_rooms(Path(args.rooms), furniture, Path(args.preview) if args.preview else None)
    if failures:
        print(f"{len(failures)} failures")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
