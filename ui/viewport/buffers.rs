//! The viewport's buffers: the meshes uploaded so far (keyed by mesh id, replaced when their
//! generation changes, each with its object uniform block) and the merged bodies, plain bodies
//! drawn as one mesh in world space.

use super::resources::Resources;
use super::shaders::{ObjectUniform, Vertex};
use super::{Draw, MeshData, ViewFrame};
use eframe::wgpu;

/// A mesh on the device.
pub(super) struct GpuMesh {
    /// The generation of the data uploaded.
    pub(super) generation: u64,
    /// Its vertex buffer.
    pub(super) vertices: wgpu::Buffer,
    /// Its index buffer.
    pub(super) indices: wgpu::Buffer,
    /// Indices to draw.
    pub(super) index_count: u32,
    /// Its object uniform block.
    pub(super) object: wgpu::Buffer,
    /// `object` bound.
    pub(super) bind_group: wgpu::BindGroup,
}

/// Bodies drawn as one mesh (`Resources::merge`): their vertices in world space, in buffers
/// that grow as needed and are rewritten whenever the group is drawn.
pub(super) struct Merged {
    /// The vertex buffer.
    pub(super) vertices: wgpu::Buffer,
    /// The index buffer.
    pub(super) indices: wgpu::Buffer,
    /// Indices to draw (0: the group is empty this render).
    pub(super) index_count: u32,
}

/// The merged groups: one per pass that may draw bodies in one render (the whole render uses
/// the first), since all writes of a submission land before its first pass.
pub(super) const MERGED_SLOTS: usize = 2;

/// A uniform buffer of `size` bytes, written with `queue.write_buffer`.
pub(super) fn uniform_buffer(device: &wgpu::Device, label: &str, size: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A bind group of `buffer` on `layout` (binding 0).
pub(super) fn bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffer: &wgpu::Buffer,
) -> wgpu::BindGroup {
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout,
        entries: &[wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() }],
    })
}

impl Resources {
    /// Puts the plain bodies among `which` (opaque, unselected) into merged group `slot`, one
    /// mesh in world space, when there are at least two; returns the draws left to draw one by
    /// one. Under lavapipe every mesh a pass switches to costs about 0.7 ms whatever its size
    /// (ten one-triangle meshes: 10 ms, one mesh drawn ten times: 3.4 ms; BENCHMARKS.md), more
    /// than a level-2 body's triangles; moving the vertices on the CPU costs microseconds.
    pub(super) fn merge(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: usize,
        view: &ViewFrame,
        which: &[usize],
    ) -> Vec<usize> {
        let plain = |d: &Draw| {
            !d.is_scene() && d.is_opaque() && d.object.rim[3] == 0.0 && !d.mesh.indices.is_empty()
        };
        let (bodies, rest): (Vec<usize>, Vec<usize>) =
            which.iter().partition(|&&i| self.merge_bodies && plain(&view.draws[i]));
        if bodies.len() < 2 {
            if let Some(m) = self.merged[slot].as_mut() {
                m.index_count = 0;
            }
            return which.to_vec();
        }
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        for &i in &bodies {
            let d = &view.draws[i];
            let m = glam::Mat4::from_cols_array_2d(&d.object.world_from_local);
            let first = vertices.len() as u32;
            vertices.extend(d.mesh.vertices.iter().map(|v| Vertex {
                position: m.transform_point3(v.position.into()).into(),
                normal: m.transform_vector3(v.normal.into()).into(),
                ..*v
            }));
            indices.extend(d.mesh.indices.iter().map(|k| k + first));
        }
        let bytes = bytemuck::cast_slice::<Vertex, u8>(&vertices);
        let index_bytes = bytemuck::cast_slice::<u32, u8>(&indices);
        let fits = self.merged[slot].as_ref().is_some_and(|m| {
            m.vertices.size() >= bytes.len() as u64 && m.indices.size() >= index_bytes.len() as u64
        });
        if !fits {
            let buffer = |label, usage, len: usize| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: (len as u64).next_power_of_two().max(256),
                    usage: usage | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            self.merged[slot] = Some(Merged {
                vertices: buffer("posa merged vertices", wgpu::BufferUsages::VERTEX, bytes.len()),
                indices: buffer(
                    "posa merged indices",
                    wgpu::BufferUsages::INDEX,
                    index_bytes.len(),
                ),
                index_count: 0,
            });
        }
        let m = self.merged[slot].as_mut().expect("made above");
        queue.write_buffer(&m.vertices, 0, bytes);
        queue.write_buffer(&m.indices, 0, index_bytes);
        m.index_count = indices.len() as u32;
        rest
    }

    /// Uploads `mesh` unless the device has its generation already.
    pub(super) fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, mesh: &MeshData) {
        if self.meshes.get(&mesh.id).is_some_and(|m| m.generation == mesh.generation) {
            return;
        }
        let bytes = bytemuck::cast_slice::<Vertex, u8>(&mesh.vertices);
        let index_bytes = bytemuck::cast_slice::<u32, u8>(&mesh.indices);
        let reuse = self.meshes.get(&mesh.id).is_some_and(|m| {
            m.vertices.size() == bytes.len() as u64 && m.indices.size() == index_bytes.len() as u64
        });
        if reuse {
            // same topology: overwrite in place (a body moving or changing colour mode)
            let m = self.meshes.get_mut(&mesh.id).expect("checked above");
            queue.write_buffer(&m.vertices, 0, bytes);
            queue.write_buffer(&m.indices, 0, index_bytes);
            m.generation = mesh.generation;
            return;
        }
        let buffer = |label, usage, contents: &[u8]| {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (contents.len() as u64).max(4).next_multiple_of(4),
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            queue.write_buffer(&b, 0, contents);
            b
        };
        let object = uniform_buffer(device, "posa object", std::mem::size_of::<ObjectUniform>());
        let bind_group = bind(device, &self.object_layout, &object);
        self.meshes.insert(
            mesh.id,
            GpuMesh {
                generation: mesh.generation,
                vertices: buffer("posa vertices", wgpu::BufferUsages::VERTEX, bytes),
                indices: buffer("posa indices", wgpu::BufferUsages::INDEX, index_bytes),
                index_count: mesh.indices.len() as u32,
                object,
                bind_group,
            },
        );
    }
}
