#!/usr/bin/env python3
"""Builds assets/furniture/: one GLB per piece listed in pieces.json, normalised to y-up metres,
standing on y = 0 and centred in x and z, with the source's node, mesh and material names and
its textures (at most 512 px), plus manifest.json with provenance and measured orientation.

    python tools/furniture/build_furniture.py --quaternius DIR --kaykit DIR --polyhaven DIR \
        --kenney DIR [--out assets/furniture]

Each DIR is a clone of the upstream repository (a work tree or a git directory, bare or not);
README.md beside this script says which repository and commit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.dont_write_bytecode = True  # no __pycache__ in the repository

from meshio import GlbWriter, Piece, Source, read_fbx_ascii, read_gltf, shrink_image  # noqa: E402
from orient import measure  # noqa: E402

def load_piece(spec, src_cfg, src: Source) -> tuple[Piece, str]:
    rel = src_cfg["dir"] + spec["name"] + src_cfg["ext"]
    if src_cfg["format"] == "fbx":
        return read_fbx_ascii(src, rel), rel
    return read_gltf(src, rel), rel


def normalise(piece: Piece, scale: float) -> Piece:
    m = np.diag([scale, scale, scale, 1.0])
    p = piece.transformed(m)
    lo, hi = p.bounds()
    t = np.eye(4)
    t[:3, 3] = [-(lo[0] + hi[0]) / 2, -lo[1], -(lo[2] + hi[2]) / 2]
    p = p.transformed(t)
    # rounding keeps the files stable across numpy versions and platforms
    for n in p.nodes:
        for pr in n.prims:
            pr.pos = np.round(pr.pos, 6)
            if pr.nrm is not None:
                pr.nrm = np.round(pr.nrm, 6)
            if pr.uv is not None:
                pr.uv = np.round(pr.uv, 6)
    return p


def shrink_textures(piece: Piece, max_px: int) -> Piece:
    piece.images = [shrink_image(im, max_px) for im in piece.images]
    return piece


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quaternius", required=True, help="trebeljahr/quaternius-showcase")
    ap.add_argument("--kaykit", "--pali", dest="kaykit", required=True, help="rametta/Pali")
    ap.add_argument("--polyhaven", required=True, help="RobotLocomotion/models")
    ap.add_argument("--kenney", required=True, help="beep2bleep/FreeAssetsByKenneyNLandQuaternius")
    ap.add_argument("--out", default=str(HERE.parent.parent / "assets" / "furniture"))
    ap.add_argument("--pieces", default=str(HERE / "pieces.json"))
    ap.add_argument("--max-texture", type=int, default=512)
    ap.add_argument("--any-commit", action="store_true",
                    help="accept checkouts at other commits than pieces.json names")
    args = ap.parse_args(argv)

    cfg = json.loads(Path(args.pieces).read_text())
    sources = {}
    for key, sc in cfg["sources"].items():
        s = Source(getattr(args, key), None if args.any_commit else sc["commit"])
        got = s.commit()
        if got is None:
            print(f"warning: {key}: {s.path} is no git checkout; recording commit {sc['commit']} unchecked")
        elif got != sc["commit"] and not args.any_commit:
            sys.exit(f"{key}: checkout is at {got}, pieces.json wants {sc['commit']} (or pass --any-commit)")
        sources[key] = s
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = []
    for spec in cfg["pieces"]:
        sc = cfg["sources"][spec["source"]]
        raw, rel = load_piece(spec, sc, sources[spec["source"]])
        scale = spec.get("scale", sc["scale"])
        piece = shrink_textures(normalise(raw, scale), args.max_texture)
        w = GlbWriter()
        w.add_piece(piece)
        fname = spec["id"] + ".glb"
        w.write(out / fname)
        lo, hi = piece.bounds()
        textured = any("baseColorTexture" in m.textures for m in piece.materials)
        entry = {
            "id": spec["id"],
            "file": fname,
            "category": spec["category"],
            "source_repo": sc["repo"],
            "source_commit": sources[spec["source"]].commit() or sc["commit"],
            "source_path": rel,
            "author": sc["author"],
            "licence": sc["licence"],
            "licence_file": sc["licence_file"],
            "scale_applied": scale,
            "triangles": piece.triangles(),
            "textured": textured,
            "size_m": [round(float(x), 4) for x in hi - lo],
        }
        if "bed_size" in spec:
            entry["bed_size"] = spec["bed_size"]
        entry.update(measure(piece, spec["category"]))
        if "front" in spec:
            # the side with doors, drawers or the knee space, read off pictures of each piece
            entry["front"] = spec["front"]
        manifest.append(entry)
        print(f"{fname:45s} {entry['triangles']:6d} tris  size {entry['size_m']}  "
              + " ".join(f"{k}={v}" for k, v in entry.items() if k in ("head_end", "backrest_side", "faces")))
    doc = {
        "about": "Development furniture: one GLB per piece, y-up, metres, standing on y = 0, centred in x and z. "
                 "Node, mesh and material names are the source's. head_end (beds) is the side of the headboard "
                 "and pillows; backrest_side (seats) is the side of the backrest, faces the opposite side, the "
                 "direction a seated person looks. Both were measured from the geometry (tools/furniture/orient.py) "
                 "and checked on pictures. Rebuild with tools/furniture/build_furniture.py.",
        "pieces": manifest,
    }
    (out / "manifest.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"{len(manifest)} pieces")


if __name__ == "__main__":
    main()
