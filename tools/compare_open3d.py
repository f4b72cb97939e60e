#!/usr/bin/env python3
"""Times Open3D's RaycastingScene.compute_signed_distance on the grid that `posa sdf` builds for
the same scene, voxel and padding, on the same machine, so the two compare as a ratio measured in
one run. Not part of CI (it needs PyPI's open3d-cpu):

    python3 -m pip install open3d-cpu numpy
    python3 tools/compare_open3d.py assets/scenes/demo_room.glb --voxel 0.02

It prints both times and the ratio. posa's figure includes its sign rule and labels; Open3D's is
distance plus its own (ray-parity) sign, which is wrong for rooms (REFERENCE.md §5).
"""
import argparse, re, subprocess, time
import numpy as np
import open3d as o3d

ap = argparse.ArgumentParser()
ap.add_argument('scene')
ap.add_argument('--voxel', type=float, default=0.02)
ap.add_argument('--padding', type=float, default=0.1)
ap.add_argument('--posa', default='target/release/posa')
args = ap.parse_args()

mesh = o3d.io.read_triangle_mesh(args.scene)
verts = np.asarray(mesh.vertices, dtype=np.float32)
tris = np.asarray(mesh.triangles, dtype=np.uint32)
lo = verts.min(0) - args.padding
hi = verts.max(0) + args.padding
dims = (np.ceil((hi - lo) / args.voxel) + 1).astype(int)
axes = [lo[i] + np.arange(dims[i], dtype=np.float32) * args.voxel for i in range(3)]
z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing='ij')
pts = np.stack([x.ravel(), y.ravel(), z.ravel()], 1).astype(np.float32)

scene = o3d.t.geometry.RaycastingScene()
scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(tris))
t = time.perf_counter()
scene.compute_signed_distance(o3d.core.Tensor(pts))
o3d_s = time.perf_counter() - t

out = subprocess.run([args.posa, 'sdf', args.scene, '--voxel', str(args.voxel), '--no-cache'],
                     capture_output=True, text=True, check=True).stdout
posa_s = float(re.search(r'time:\s+([0-9.]+) s', out).group(1))
m = len(pts) / 1e6
print(f'grid: {dims.tolist()} = {len(pts)} points, {len(tris)} triangles')
print(f'open3d: {o3d_s:.2f} s ({o3d_s / m:.2f} s per M points)')
print(f'posa:   {posa_s:.2f} s ({posa_s / m:.2f} s per M points)')
print(f'ratio open3d / posa: {o3d_s / posa_s:.2f}')
