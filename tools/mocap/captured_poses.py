#!/usr/bin/env python3
"""Build the captured pose library (assets/poses/captured/) from CMU motion capture.

The sources are cgspeed's BVH conversion of the CMU Graphics Lab Motion Capture Database, as
mirrored in github.com/una-dinosauria/cmu-mocap. A pose is one frame of a clip, named by the
character offset it was cut at: the first complete line after that offset of the clip's file.

    python3 tools/mocap/captured_poses.py fetch --out CUTS   # download the clips, cut the frames
    python3 tools/mocap/captured_poses.py build --cuts CUTS  # retarget and write the library

`fetch` needs the network; `build` runs `posa poses import` (target/release/posa, or $POSA) and
writes assets/poses/captured/poses.jsonl. The clips (source path and commit, the clip's
description in the CMU index), each pose's character offset, name, family and one-line
description are in assets/poses/captured/manifest.json, which both read. The cuts of the
bundled poses are kept in tests/data/mocap/cmu_cuts/, so `build --cuts tests/data/mocap/cmu_cuts`
rebuilds the library without the network.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LIB = os.path.join(ROOT, "assets", "poses", "captured")
RAW = "https://raw.githubusercontent.com/una-dinosauria/cmu-mocap/{commit}/{path}"

FAMILY_WORDS = {
    "standing": "Standing",
    "sitting": "Sitting on a seat",
    "sitting_floor": "Sitting on the floor",
    "lying": "Lying",
    "kneeling": "Kneeling",
    "crouching": "Crouching",
}


def clips():
    with open(os.path.join(LIB, "manifest.json")) as f:
        return json.load(f)


def cut(text, offsets):
    """The header of a BVH text and the first complete line after each character offset."""
    at = text.index("MOTION")
    header = text[:at]
    lines = []
    for off in offsets:
        nl = text.index("\n", off)
        end = text.index("\n", nl + 1)
        line = text[nl + 1:end].strip()
        if len(line.split()) != 96:
            sys.exit(f"offset {off}: the line after it has {len(line.split())} values, not 96")
        lines.append(line)
    return header, lines


def write_bvh(path, header, lines):
    with open(path, "w") as f:
        f.write(header.rstrip() + "\nMOTION\nFrames: %d\nFrame Time: .0083333\n" % len(lines))
        f.write("\n".join(lines) + "\n")


def fetch(args):
    spec = clips()
    os.makedirs(args.out, exist_ok=True)
    for c in spec["clips"]:
        url = RAW.format(commit=c["commit"], path=c["path"])
        print(f"{c['clip']}: {url}", file=sys.stderr)
        text = urllib.request.urlopen(url, timeout=60).read().decode("ascii")
        header, lines = cut(text, [p["offset"] for p in c["poses"]])
        write_bvh(os.path.join(args.out, c["clip"] + ".bvh"), header, lines)


def build(args):
    spec = clips()
    posa = os.environ.get("POSA", os.path.join(ROOT, "target", "release", "posa"))
    poses = []
    with tempfile.TemporaryDirectory() as tmp:
        for c in spec["clips"]:
            bvh = os.path.join(args.cuts, c["clip"] + ".bvh")
            out = os.path.join(tmp, c["clip"])
            subprocess.run(
                [posa, "poses", "import", bvh, "--every", "1", "--name", "x", "--out", out],
                check=True, stdout=subprocess.DEVNULL)
            for k, p in enumerate(c["poses"]):
                with open(os.path.join(out, "x_f%05d.json" % k)) as f:
                    pose = json.load(f)
                if pose["family"] != p["family"]:
                    print(f"{p['name']}: the pose now reads as {pose['family']}, the manifest "
                          f"says {p['family']}", file=sys.stderr)
                pose["name"] = p["name"]
                pose["family"] = p["family"]
                pose["description"] = f"{p['what']}; CMU {c['clip']}, \"{c['description']}\"."
                # 1e-5 rad is far below what a retarget or an eye can tell apart
                pose["global_orient"] = [round(x, 5) for x in pose["global_orient"]]
                pose["body_pose"] = {j: [round(x, 5) for x in r] for j, r in pose["body_pose"].items()}
                poses.append(pose)
    with open(os.path.join(LIB, "poses.jsonl"), "w") as f:
        for p in poses:
            f.write(json.dumps(p, sort_keys=True, separators=(",", ":")) + "\n")
    print(f"{len(poses)} poses -> {LIB}/poses.jsonl")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("fetch")
    f.add_argument("--out", required=True)
    b = sub.add_parser("build")
    b.add_argument("--cuts", required=True)
    a = ap.parse_args()
    fetch(a) if a.cmd == "fetch" else build(a)


main()
