"""Reading the upstream furniture (glTF, GLB, ASCII FBX) into one small in-memory model and
writing GLB and OBJ files from it.

The model keeps what the project cares about: node names, mesh names, material names, base
colours, texture images and UVs. Node transforms are baked into the vertices when reading, so a
piece is a flat list of nodes, each with a mesh made of primitives.
"""

from __future__ import annotations

import io
import json
import math
import re
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image


# --------------------------------------------------------------------------------------------
# the model


@dataclass
class Prim:
    material: int  # index into Piece.materials, -1 for none
    pos: np.ndarray  # (n, 3) float64
    nrm: np.ndarray | None  # (n, 3)
    uv: np.ndarray | None  # (n, 2)
    idx: np.ndarray  # (m, 3) int64


@dataclass
class Node:
    name: str
    mesh_name: str
    prims: list[Prim]


@dataclass
class Material:
    name: str
    base_color: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0, 1.0])
    metallic: float = 0.0
    roughness: float = 0.8
    # slot name -> image index; slots as in glTF (baseColorTexture, normalTexture, ...)
    textures: dict[str, int] = field(default_factory=dict)
    alpha_mode: str | None = None
    alpha_cutoff: float | None = None
    double_sided: bool = False


@dataclass
class ImageData:
    name: str
    mime: str  # image/png or image/jpeg
    data: bytes


@dataclass
class Piece:
    nodes: list[Node]
    materials: list[Material]
    images: list[ImageData]

    def all_positions(self) -> np.ndarray:
        return np.concatenate([p.pos for n in self.nodes for p in n.prims])

    def triangles(self) -> int:
        return int(sum(len(p.idx) for n in self.nodes for p in n.prims))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        v = self.all_positions()
        return v.min(0), v.max(0)

    def transformed(self, m: np.ndarray) -> "Piece":
        """A copy with every vertex moved by the 4x4 matrix m (normals by its inverse transpose)."""
        nm = np.linalg.inv(m[:3, :3]).T
        nodes = []
        for n in self.nodes:
            prims = []
            for p in n.prims:
                pos = p.pos @ m[:3, :3].T + m[:3, 3]
                nrm = None
                if p.nrm is not None:
                    nrm = p.nrm @ nm.T
                    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
                idx = p.idx
                if np.linalg.det(m[:3, :3]) < 0:
                    idx = idx[:, [0, 2, 1]]
                prims.append(Prim(p.material, pos, nrm, p.uv, idx))
            nodes.append(Node(n.name, n.mesh_name, prims))
        return Piece(nodes, self.materials, self.images)


# --------------------------------------------------------------------------------------------
# reading files from a git dir (bare or .git) or a work tree


class Source:
    """A local copy of an upstream repository: a clone's work tree (its files are read, and its
    HEAD is the commit), a git directory (bare, or a clone's .git; files are read at `commit`,
    or at HEAD), or a plain folder of files without git (no commit known)."""

    def __init__(self, path: str | Path, commit: str | None = None):
        self.path = Path(path)
        self.git_dir = None
        for cand in (self.path, self.path / ".git"):
            if (cand / "HEAD").is_file() and (cand / "objects").is_dir():
                self.git_dir = cand
                break
        self.work_tree = None if self.git_dir == self.path else self.path
        self.want = commit
        self._commit = None

    def _git(self, *args) -> bytes:
        return subprocess.run(["git", "--git-dir", str(self.git_dir), *args],
                              check=True, capture_output=True).stdout

    def commit(self) -> str | None:
        """The commit whose files are read, or None for a folder without git."""
        if self._commit is None and self.git_dir is not None:
            rev = "HEAD" if self.work_tree is not None or not self.want else self.want
            self._commit = self._git("rev-parse", rev + "^{commit}").decode().strip()
        return self._commit

    def read(self, rel: str) -> bytes:
        if self.work_tree is not None and (self.work_tree / rel).is_file():
            return (self.work_tree / rel).read_bytes()
        if self.git_dir is None:
            raise FileNotFoundError(f"{self.path}: no file {rel}")
        return self._git("show", f"{self.commit()}:{rel}")


# --------------------------------------------------------------------------------------------
# glTF / GLB

_COMP = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
         5126: np.float32}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _quat_mat(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _node_matrix(n):
    if "matrix" in n:
        return np.array(n["matrix"], dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    s = np.array(n.get("scale", [1, 1, 1]), dtype=np.float64)
    r = _quat_mat(n.get("rotation", [0, 0, 0, 1]))
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = n.get("translation", [0, 0, 0])
    return m


def read_gltf(src: Source, rel: str) -> Piece:
    raw = src.read(rel)
    base = rel.rsplit("/", 1)[0] + "/" if "/" in rel else ""
    bin_chunk = None
    if raw[:4] == b"glTF":
        jlen = struct.unpack("<I", raw[12:16])[0]
        j = json.loads(raw[20:20 + jlen])
        off = 20 + jlen
        if off < len(raw):
            blen = struct.unpack("<I", raw[off:off + 4])[0]
            bin_chunk = raw[off + 8:off + 8 + blen]
    else:
        j = json.loads(raw)
    buffers = []
    for b in j.get("buffers", []):
        if "uri" in b:
            buffers.append(src.read(base + b["uri"]))
        else:
            buffers.append(bin_chunk)

    def view_bytes(vi):
        v = j["bufferViews"][vi]
        b = buffers[v["buffer"]]
        o = v.get("byteOffset", 0)
        return b[o:o + v["byteLength"]], v.get("byteStride")

    def accessor(ai):
        a = j["accessors"][ai]
        dt = np.dtype(_COMP[a["componentType"]])
        nc = _NCOMP[a["type"]]
        data, stride = view_bytes(a["bufferView"])
        o = a.get("byteOffset", 0)
        cnt = a["count"]
        if stride and stride != dt.itemsize * nc:
            arr = np.ndarray((cnt, nc), dtype=dt, buffer=data, offset=o, strides=(stride, dt.itemsize))
        else:
            arr = np.frombuffer(data, dtype=dt, count=cnt * nc, offset=o).reshape(cnt, nc)
        arr = arr.astype(np.float64 if dt == np.float32 else np.int64)
        if a.get("normalized") and dt != np.float32:
            arr = arr / float(np.iinfo(dt).max)
        return arr

    images = []
    for im in j.get("images", []):
        if "uri" in im:
            data = src.read(base + im["uri"])
        else:
            data, _ = view_bytes(im["bufferView"])
        mime = im.get("mimeType") or ("image/png" if data[:4] == b"\x89PNG" else "image/jpeg")
        images.append(ImageData(im.get("name", ""), mime, bytes(data)))
    textures = j.get("textures", [])
    materials = []
    for m in j.get("materials", []):
        pbr = m.get("pbrMetallicRoughness", {})
        mat = Material(
            name=m.get("name", ""),
            base_color=list(pbr.get("baseColorFactor", [1, 1, 1, 1])),
            metallic=pbr.get("metallicFactor", 1.0),
            roughness=pbr.get("roughnessFactor", 1.0),
            alpha_mode=m.get("alphaMode"),
            alpha_cutoff=m.get("alphaCutoff"),
            double_sided=m.get("doubleSided", False))
        for slot, t in list(pbr.items()) + list(m.items()):
            if slot.endswith("Texture") and isinstance(t, dict):
                mat.textures[slot] = textures[t["index"]]["source"]
        materials.append(mat)

    nodes = []
    scene = j["scenes"][j.get("scene", 0)]

    def walk(ni, parent):
        n = j["nodes"][ni]
        world = parent @ _node_matrix(n)
        if "mesh" in n:
            mesh = j["meshes"][n["mesh"]]
            prims = []
            for p in mesh["primitives"]:
                if p.get("mode", 4) != 4:
                    continue
                pos = accessor(p["attributes"]["POSITION"])
                nrm = accessor(p["attributes"]["NORMAL"]) if "NORMAL" in p["attributes"] else None
                uv = accessor(p["attributes"]["TEXCOORD_0"]) if "TEXCOORD_0" in p["attributes"] else None
                if "indices" in p:
                    idx = accessor(p["indices"]).reshape(-1, 3)
                else:
                    idx = np.arange(len(pos)).reshape(-1, 3)
                prims.append(Prim(p.get("material", -1), pos, nrm, uv, idx))
            piece = Piece([Node(n.get("name", ""), mesh.get("name", ""), prims)], [], [])
            nodes.extend(piece.transformed(world).nodes)
        for c in n.get("children", []):
            walk(c, world)

    for ni in scene["nodes"]:
        walk(ni, np.eye(4))
    return Piece(nodes, materials, images)


# --------------------------------------------------------------------------------------------
# ASCII FBX (the subset Kenney's Asset Forge exports use)

_TOK = re.compile(r'"[^"]*"|;[^\n]*|[A-Za-z_][\w|]*:|\*\d+|[-+]?[\d.]+(?:[eE][-+]?\d+)?|[{}]|,|[^\s,{}]+')


class _FbxNode:
    __slots__ = ("name", "props", "children")

    def __init__(self, name, props):
        self.name, self.props, self.children = name, props, []

    def find(self, name):
        return [c for c in self.children if c.name == name]

    def first(self, name):
        f = self.find(name)
        return f[0] if f else None


def _fbx_value(t):
    if t.startswith('"'):
        return t[1:-1]
    try:
        return float(t) if any(c in t for c in ".eE") else int(t)
    except ValueError:
        return t


def _parse_fbx_ascii(text: str) -> _FbxNode:
    toks = [t for t in _TOK.findall(text) if not t.startswith(";")]
    root = _FbxNode("", [])
    stack = [root]
    i = 0
    n = len(toks)
    while i < n:
        t = toks[i]
        if t == "}":
            stack.pop()
            i += 1
            continue
        if not t.endswith(":") or t.startswith('"'):
            raise ValueError(f"FBX: unexpected token {t!r}")
        node = _FbxNode(t[:-1], [])
        stack[-1].children.append(node)
        i += 1
        while i < n:
            t = toks[i]
            if t == ",":
                i += 1
                continue
            if t == "{":
                stack.append(node)
                i += 1
                break
            if t == "}" or (t.endswith(":") and not t.startswith('"')):
                break
            if not t.startswith("*"):
                node.props.append(_fbx_value(t))
            i += 1
    return root


def _props70(node):
    out = {}
    p70 = node.first("Properties70")
    if p70:
        for p in p70.find("P"):
            out[p.props[0]] = p.props[4:]
    return out


def _euler(deg, order):
    rx, ry, rz = (math.radians(a) for a in deg)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    X = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    # FBX EFbxRotationOrder: the first letter is applied first
    seq = {0: "XYZ", 1: "XZY", 2: "YZX", 3: "YXZ", 4: "ZXY", 5: "ZYX"}[order]
    m = np.eye(3)
    for a in seq:
        m = {"X": X, "Y": Y, "Z": Z}[a] @ m
    return m


def read_fbx_ascii(src: Source, rel: str) -> Piece:
    text = src.read(rel).decode("utf-8", "replace")
    root = _parse_fbx_ascii(text)
    gs = _props70(root.first("GlobalSettings"))
    if gs.get("UpAxis", [1])[0] != 1 or gs.get("FrontAxis", [2])[0] != 2:
        raise ValueError(f"{rel}: only Y-up FBX files are supported")
    objs = root.first("Objects")
    models, geoms, mats = {}, {}, {}
    for o in objs.children:
        oid = o.props[0]
        name = o.props[1].split("::", 1)[-1] if len(o.props) > 1 else ""
        if o.name == "Model":
            models[oid] = (name, o)
        elif o.name == "Geometry":
            geoms[oid] = (name, o)
        elif o.name == "Material":
            mats[oid] = (name, o)
    parent, model_geom, model_mats = {}, {}, {}
    for c in root.first("Connections").find("C"):
        if c.props[0] != "OO":
            continue
        child, par = c.props[1], c.props[2]
        if child in models:
            parent[child] = par
        elif child in geoms and par in models:
            model_geom[par] = child
        elif child in mats and par in models:
            model_mats.setdefault(par, []).append(child)

    def local(oid):
        p = _props70(models[oid][1])
        m = np.eye(4)
        t = p.get("Lcl Translation", [0, 0, 0])
        r = p.get("Lcl Rotation", [0, 0, 0])
        s = p.get("Lcl Scaling", [1, 1, 1])
        pre = p.get("PreRotation", [0, 0, 0])
        order = int(p.get("RotationOrder", [0])[0])
        rot = _euler(pre, 0) @ _euler(r, order)
        m[:3, :3] = rot * np.array(s, dtype=np.float64)[None, :]
        m[:3, 3] = t
        g = np.eye(4)
        g[:3, 3] = p.get("GeometricTranslation", [0, 0, 0])
        return m, g

    def world(oid):
        m, _ = local(oid)
        par = parent.get(oid, 0)
        return (world(par) if par in models else np.eye(4)) @ m

    unit = gs.get("UnitScaleFactor", [1.0])[0] / 100.0  # file units -> metres
    materials: list[Material] = []
    mat_index = {}
    for mid, (mname, mo) in mats.items():
        p = _props70(mo)
        col = p.get("DiffuseColor", p.get("Diffuse", [0.8, 0.8, 0.8]))
        mat_index[mid] = len(materials)
        materials.append(Material(mname, [float(col[0]), float(col[1]), float(col[2]), 1.0], 0.0, 0.8))

    def arr(node, name):
        a = node.first(name)
        return np.array(a.first("a").props, dtype=np.float64) if a is not None else None

    nodes = []
    for oid in models:  # file order
        if oid not in model_geom:
            continue
        name, _ = models[oid]
        gname, go = geoms[model_geom[oid]]
        verts = arr(go, "Vertices").reshape(-1, 3)
        pvi = arr(go, "PolygonVertexIndex").astype(np.int64)
        # polygons
        polys, cur = [], []
        for k, v in enumerate(pvi):
            if v < 0:
                cur.append((k, -v - 1))
                polys.append(cur)
                cur = []
            else:
                cur.append((k, v))
        def layer(lname, key, idxkey):
            le = go.first(lname)
            if le is None:
                return None, None, None
            mapping = le.first("MappingInformationType").props[0]
            ref = le.first("ReferenceInformationType").props[0]
            data = np.array(le.first(key).first("a").props, dtype=np.float64)
            idx = None
            if ref in ("IndexToDirect", "Index") and le.first(idxkey) is not None:
                idx = np.array(le.first(idxkey).first("a").props, dtype=np.int64)
            return mapping, data, idx
        nmap, ndat, nidx = layer("LayerElementNormal", "Normals", "NormalsIndex")
        umap, udat, uidx = layer("LayerElementUV", "UV", "UVIndex")
        me = go.first("LayerElementMaterial")
        if me is not None:
            mmap = me.first("MappingInformationType").props[0]
            mdat = np.array(me.first("Materials").first("a").props, dtype=np.int64)
        else:
            mmap, mdat = "AllSame", np.zeros(1, dtype=np.int64)

        def fetch(mapping, data, idx, comp, k, v):
            if data is None:
                return None
            data = data.reshape(-1, comp)
            j_ = k if mapping == "ByPolygonVertex" else v
            if idx is not None:
                j_ = idx[j_]
            return data[j_]

        mat_ids = model_mats.get(oid, [])
        per_mat: dict[int, list] = {}
        for pi, poly in enumerate(polys):
            ml = int(mdat[0] if mmap == "AllSame" else mdat[pi])
            corners = []
            for k, v in poly:
                corners.append((verts[v], fetch(nmap, ndat, nidx, 3, k, v), fetch(umap, udat, uidx, 2, k, v)))
            for a in range(1, len(corners) - 1):
                per_mat.setdefault(ml, []).append((corners[0], corners[a], corners[a + 1]))
        w = world(oid)
        _, g = local(oid)
        full = w @ g
        full = np.diag([unit, unit, unit, 1.0]) @ full
        prims = []
        for ml in sorted(per_mat):
            tris = per_mat[ml]
            pos = np.array([c[0] for t in tris for c in t])
            nrm = np.array([c[1] for t in tris for c in t]) if ndat is not None else None
            uv = np.array([c[2] for t in tris for c in t]) if udat is not None else None
            idx = np.arange(len(pos)).reshape(-1, 3)
            gm = mat_index[mat_ids[ml]] if ml < len(mat_ids) else -1
            pos, nrm, uv, idx = weld(pos, nrm, uv, idx)
            prims.append(Prim(gm, pos, nrm, None, idx))  # Kenney's UVs address no texture
        piece = Piece([Node(name, gname or name, prims)], [], [])
        nodes.extend(piece.transformed(full).nodes)
    return Piece(nodes, materials, [])


def weld(pos, nrm, uv, idx):
    """Merges corners that are equal in position, normal and UV."""
    cols = [np.round(pos, 6)]
    if nrm is not None:
        cols.append(np.round(nrm, 4))
    if uv is not None:
        cols.append(np.round(uv, 6))
    key = np.concatenate(cols, axis=1)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep first-seen order, so the output is stable
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    sel = first[order]
    new_idx = rank[inv.reshape(-1)][idx]
    return (pos[sel], None if nrm is None else nrm[sel], None if uv is None else uv[sel], new_idx)


# --------------------------------------------------------------------------------------------
# images


def shrink_image(img: ImageData, max_px: int = 512) -> ImageData:
    """At most max_px on a side; PNG stays PNG (and keeps alpha), everything else is JPEG."""
    im = Image.open(io.BytesIO(img.data))
    im.load()
    w, h = im.size
    if max(w, h) > max_px:
        s = max_px / max(w, h)
        im = im.resize((max(1, round(w * s)), max(1, round(h * s))), Image.LANCZOS)
    out = io.BytesIO()
    if img.mime == "image/png":
        if im.mode not in ("RGB", "RGBA", "L", "LA"):
            im = im.convert("RGBA")
        im.save(out, format="PNG", optimize=True)
        return ImageData(img.name, "image/png", out.getvalue())
    if im.mode != "RGB":
        im = im.convert("RGB")
    im.save(out, format="JPEG", quality=85, optimize=True)
    return ImageData(img.name, "image/jpeg", out.getvalue())


# --------------------------------------------------------------------------------------------
# GLB writing


class GlbWriter:
    """Collects meshes, materials, images and nodes and writes one GLB."""

    def __init__(self, generator="posa tools/furniture"):
        self.j = {"asset": {"version": "2.0", "generator": generator}, "scene": 0,
                  "scenes": [{"name": "Scene", "nodes": []}], "nodes": [], "meshes": [],
                  "materials": [], "accessors": [], "bufferViews": [], "buffers": []}
        self.bin = bytearray()

    def _view(self, data: bytes, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target:
            v["target"] = target
        self.bin += data
        self.j["bufferViews"].append(v)
        return len(self.j["bufferViews"]) - 1

    def _accessor(self, arr: np.ndarray, kind: str, minmax=False, target=None):
        if kind == "idx":
            a = np.ascontiguousarray(arr.reshape(-1), dtype=np.uint32)
            acc = {"componentType": 5125, "type": "SCALAR", "count": int(a.size)}
        else:
            a = np.ascontiguousarray(arr, dtype=np.float32)
            acc = {"componentType": 5126, "type": {2: "VEC2", 3: "VEC3"}[a.shape[1]], "count": int(a.shape[0])}
            if minmax:
                acc["min"] = [float(x) for x in a.min(0)]
                acc["max"] = [float(x) for x in a.max(0)]
        acc["bufferView"] = self._view(a.tobytes(), target)
        self.j["accessors"].append(acc)
        return len(self.j["accessors"]) - 1

    def add_image(self, img: ImageData) -> int:
        """Adds an image and a texture reading it; an image with the same bytes is shared."""
        seen = self.__dict__.setdefault("_images_seen", {})
        if img.data in seen:
            return seen[img.data]
        self.j.setdefault("images", []).append(
            {"name": img.name, "mimeType": img.mime, "bufferView": self._view(img.data)})
        self.j.setdefault("samplers", [{"magFilter": 9729, "minFilter": 9987}])
        self.j.setdefault("textures", []).append({"sampler": 0, "source": len(self.j["images"]) - 1})
        seen[img.data] = len(self.j["textures"]) - 1
        return seen[img.data]

    def add_material(self, m: Material, tex_of_image: dict[int, int]) -> int:
        pbr = {"baseColorFactor": [float(x) for x in m.base_color], "metallicFactor": float(m.metallic),
               "roughnessFactor": float(m.roughness)}
        out = {"name": m.name, "pbrMetallicRoughness": pbr}
        for slot, im in m.textures.items():
            if im not in tex_of_image:
                continue
            ref = {"index": tex_of_image[im]}
            if slot in ("baseColorTexture", "metallicRoughnessTexture"):
                pbr[slot] = ref
            else:
                out[slot] = ref
        if m.alpha_mode:
            out["alphaMode"] = m.alpha_mode
        if m.alpha_cutoff is not None:
            out["alphaCutoff"] = m.alpha_cutoff
        if m.double_sided:
            out["doubleSided"] = True
        self.j["materials"].append(out)
        return len(self.j["materials"]) - 1

    def add_mesh(self, name: str, prims: list[Prim], mat_map: dict[int, int]) -> int:
        out = []
        for p in prims:
            attrs = {"POSITION": self._accessor(p.pos, "vec", True, 34962)}
            if p.nrm is not None:
                attrs["NORMAL"] = self._accessor(p.nrm, "vec", False, 34962)
            if p.uv is not None:
                attrs["TEXCOORD_0"] = self._accessor(p.uv, "vec", False, 34962)
            prim = {"attributes": attrs, "indices": self._accessor(p.idx, "idx", target=34963)}
            if p.material >= 0 and p.material in mat_map:
                prim["material"] = mat_map[p.material]
            out.append(prim)
        self.j["meshes"].append({"name": name, "primitives": out})
        return len(self.j["meshes"]) - 1

    def add_node(self, name: str, mesh: int | None = None, translation=None, rotation=None,
                 children=None, root=True) -> int:
        n = {"name": name}
        if mesh is not None:
            n["mesh"] = mesh
        if translation is not None and any(abs(x) > 0 for x in translation):
            n["translation"] = [float(x) for x in translation]
        if rotation is not None and abs(rotation[3] - 1.0) > 1e-12:
            n["rotation"] = [float(x) for x in rotation]
        if children:
            n["children"] = children
        self.j["nodes"].append(n)
        k = len(self.j["nodes"]) - 1
        if root:
            self.j["scenes"][0]["nodes"].append(k)
        return k

    def add_piece(self, piece: Piece, translation=None, rotation=None, names=None,
                  cache=None) -> list[int]:
        """Adds a piece's nodes; `cache` (a dict kept by the caller) shares the meshes,
        materials and images of a piece added before."""
        key = id(piece)
        if cache is not None and key in cache:
            meshes = cache[key]
        else:
            tex = {}
            used = sorted({t for m in piece.materials for t in m.textures.values()})
            for i in used:
                tex[i] = self.add_image(piece.images[i])
            mm = {i: self.add_material(m, tex) for i, m in enumerate(piece.materials)}
            meshes = [self.add_mesh(n.mesh_name, n.prims, mm) for n in piece.nodes]
            if cache is not None:
                cache[key] = meshes
        out = []
        for i, n in enumerate(piece.nodes):
            nm = names[i] if names else n.name
            out.append(self.add_node(nm, meshes[i], translation, rotation))
        return out

    def write(self, path: Path):
        while len(self.bin) % 4:
            self.bin.append(0)
        self.j["buffers"] = [{"byteLength": len(self.bin)}]
        for k in ("images", "samplers", "textures"):
            if k in self.j and not self.j[k]:
                del self.j[k]
        js = json.dumps(self.j, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
        while len(js) % 4:
            js += b" "
        total = 12 + 8 + len(js) + 8 + len(self.bin)
        with open(path, "wb") as f:
            f.write(struct.pack("<III", 0x46546C67, 2, total))
            f.write(struct.pack("<II", len(js), 0x4E4F534A))
            f.write(js)
            f.write(struct.pack("<II", len(self.bin), 0x004E4942))
            f.write(self.bin)


def read_glb_file(path: Path) -> Piece:
    """Reads a GLB written by this tool (or any GLB) from a plain path."""
    path = Path(path)
    return read_gltf(Source(path.parent), path.name)
