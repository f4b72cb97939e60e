//! The viewport's buffers: the meshes uploaded so far (keyed by mesh id, replaced when their
//! generation changes, each with its object uniform block and, for a textured scene, its
//! texture array) and the merged bodies, plain bodies drawn as one mesh in world space.

use super::resources::Resources;
use super::shaders::{ObjectUniform, Vertex};
use super::textures::TextureLayers;
use super::{Draw, MeshData, ViewFrame};
use eframe::wgpu;
use std::sync::Arc;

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
    /// The textures its vertices sample, on the device and bound (bind group 2).
    pub(super) textures: Option<(Arc<TextureLayers>, wgpu::BindGroup)>,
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
            self.upload_textures(device, queue, mesh);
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
                textures: None,
            },
        );
        self.upload_textures(device, queue, mesh);
    }

    /// Puts `mesh`'s textures on the device, unless those there are the same (the scene came
    /// back with a label changed), or drops them when it has none.
    fn upload_textures(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, mesh: &MeshData) {
        let Some(m) = self.meshes.get_mut(&mesh.id) else { return };
        let same = match (&m.textures, &mesh.textures) {
            (Some((on_device, _)), Some(new)) => Arc::ptr_eq(on_device, new),
            (None, None) => true,
            _ => false,
        };
        if same {
            return;
        }
        m.textures = mesh.textures.as_ref().and_then(|layers| {
            let bind =
                texture_array(device, queue, layers, &self.texture_layout, &self.texture_sampler)?;
            Some((layers.clone(), bind))
        });
    }
}

/// `layers` as a 2D array texture with its mips (sRGB), bound with `sampler` on `layout`;
/// `None` when it has no layers or exceeds the device's limits (the scene is then drawn in its
/// base colours, and that is said once).
fn texture_array(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    layers: &TextureLayers,
    layout: &wgpu::BindGroupLayout,
    sampler: &wgpu::Sampler,
) -> Option<wgpu::BindGroup> {
    let count = layers.sources.len() as u32;
    let limits = device.limits();
    if count == 0
        || layers.levels.is_empty()
        || layers.size > limits.max_texture_dimension_2d
        || count > limits.max_texture_array_layers
    {
        super::log_once("the scene's textures exceed this GPU's limits; drawn without them");
        return None;
    }
    let size =
        wgpu::Extent3d { width: layers.size, height: layers.size, depth_or_array_layers: count };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("posa scene textures"),
        size,
        mip_level_count: layers.levels.len() as u32,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (level, data) in layers.levels.iter().enumerate() {
        let side = (layers.size >> level).max(1);
        if data.len() != (side * side * 4 * count) as usize {
            super::log_once("the scene's texture levels are malformed; drawn without them");
            return None;
        }
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: level as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(side * 4),
                rows_per_image: Some(side),
            },
            wgpu::Extent3d { width: side, height: side, depth_or_array_layers: count },
        );
    }
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    });
    Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("posa scene textures"),
        layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(sampler) },
        ],
    }))
}
