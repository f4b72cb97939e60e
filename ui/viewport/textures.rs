//! The scene's base colour textures as the viewport samples them: one square layer each of a
//! 2D array texture, with the mip chain made here on the CPU, so that the whole room stays one
//! draw (a draw costs a software rasteriser more than its triangles; `buffers.rs`).
//!
//! Every image is resampled to the layer size, the next power of two above the largest image,
//! at most [`MAX_LAYER_SIZE`], and halved until the array with its mips fits in
//! [`MAX_BYTES`]: a room of 20 textures of 2048 pixels costs 112 MiB at 1024, not 420 MiB.
//! Texture coordinates are normalised, so a non-square image only changes its resolution. The
//! mips average 2 x 2 texels in linear light (sRGB decoded and encoded again), as the GPU would
//! filter them. Plain data, no device objects: `buffers.rs` uploads it.

use posa::scene::Scene;
use posa::texture::Texture;
use rayon::prelude::*;
use std::sync::Arc;

/// The largest layer side (downlevel GPUs support 2048; a viewport rarely shows more).
pub const MAX_LAYER_SIZE: u32 = 1024;
/// At most this many bytes for the array with its mips.
pub const MAX_BYTES: usize = 128 << 20;
/// At most this many layers (the downlevel limit of wgpu); parts of further textures are drawn
/// in their base colour.
pub const MAX_LAYERS: usize = 256;

/// A scene's textures as the layers of one array texture.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureLayers {
    /// The side of every layer at level 0, in texels (a power of two).
    pub size: u32,
    /// Mip levels, largest first; each holds every layer in order, `(size >> level)^2` RGBA
    /// texels (sRGB-encoded) a layer, rows from the top.
    pub levels: Vec<Vec<u8>>,
    /// The texture of each layer.
    pub sources: Vec<Arc<Texture>>,
}

impl TextureLayers {
    /// The layers of the scene's textures, one per distinct texture in part order, or `None`
    /// when no part has one. Reuses `previous` when it holds the same textures (the scene
    /// came back with a label changed, or the colour mode went back to materials).
    pub fn of_scene(scene: &Scene, previous: Option<&Arc<TextureLayers>>) -> Option<Arc<Self>> {
        let sources = distinct_textures(scene);
        if sources.is_empty() {
            return None;
        }
        if let Some(p) = previous
            && p.sources.len() == sources.len()
            && p.sources.iter().zip(&sources).all(|(a, b)| Arc::ptr_eq(a, b))
        {
            return Some(p.clone());
        }
        Some(Arc::new(Self::new(sources)))
    }

    /// The layers of `sources` (at most [`MAX_LAYERS`] of them are kept) within [`MAX_BYTES`].
    pub fn new(sources: Vec<Arc<Texture>>) -> Self {
        Self::within(sources, MAX_BYTES)
    }

    /// [`TextureLayers::new`] within `max_bytes` (layers of 16 texels at least).
    pub fn within(mut sources: Vec<Arc<Texture>>, max_bytes: usize) -> Self {
        sources.truncate(MAX_LAYERS);
        let largest = sources.iter().map(|t| t.width.max(t.height)).max().unwrap_or(1);
        let mut size = largest.next_power_of_two().clamp(1, MAX_LAYER_SIZE);
        let bytes = |size: u32| sources.len() * (size as usize).pow(2) * 4 * 4 / 3;
        while size > 16 && bytes(size) > max_bytes {
            size /= 2;
        }
        let firsts: Vec<Vec<u8>> = sources.par_iter().map(|t| t.resized(size, size)).collect();
        let mut chains: Vec<Vec<Vec<u8>>> = firsts
            .into_par_iter()
            .map(|first| {
                let mut chain = vec![first];
                let mut side = size;
                while side > 1 {
                    let next = half(chain.last().expect("one level at least"), side);
                    chain.push(next);
                    side /= 2;
                }
                chain
            })
            .collect();
        let count = chains.first().map_or(0, Vec::len);
        let levels = (0..count)
            .map(|level| chains.iter_mut().flat_map(|c| std::mem::take(&mut c[level])).collect())
            .collect();
        Self { size, levels, sources }
    }

    /// The layer of `texture`, if it has one.
    pub fn layer_of(&self, texture: &Arc<Texture>) -> Option<u32> {
        self.sources.iter().position(|t| Arc::ptr_eq(t, texture)).map(|i| i as u32)
    }
}

/// The scene's textures, each once, in the order of the parts that use them.
fn distinct_textures(scene: &Scene) -> Vec<Arc<Texture>> {
    let mut out: Vec<Arc<Texture>> = Vec::new();
    for p in 0..scene.parts.len() {
        if let Some(t) = scene.part_texture(p)
            && !out.iter().any(|o| Arc::ptr_eq(o, t))
        {
            out.push(t.clone());
        }
    }
    out
}

/// sRGB-encoded byte to linear light.
fn decode_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let c = i as f32 / 255.0;
            if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
        })
    })
}

/// Linear light, in 4096 steps, to the nearest sRGB-encoded byte.
fn encode_table() -> &'static [u8; 4096] {
    static TABLE: std::sync::OnceLock<[u8; 4096]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let l = i as f32 / 4095.0;
            let c = if l <= 0.0031308 { l * 12.92 } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
            (c * 255.0).round().clamp(0.0, 255.0) as u8
        })
    })
}

/// The next mip level of a square RGBA level of `side` texels: each texel the mean of four,
/// colour in linear light, alpha as it is.
fn half(level: &[u8], side: u32) -> Vec<u8> {
    let (decode, encode) = (decode_table(), encode_table());
    let (side, next) = (side as usize, (side as usize / 2).max(1));
    let mut out = vec![0u8; next * next * 4];
    for y in 0..next {
        for x in 0..next {
            let texel = |dx: usize, dy: usize| {
                let (sx, sy) = ((2 * x + dx).min(side - 1), (2 * y + dy).min(side - 1));
                (sy * side + sx) * 4
            };
            let corners = [texel(0, 0), texel(1, 0), texel(0, 1), texel(1, 1)];
            let o = (y * next + x) * 4;
            for k in 0..3 {
                let sum: f32 = corners.iter().map(|&i| decode[level[i + k] as usize]).sum();
                out[o + k] = encode[((sum * 0.25) * 4095.0).round() as usize];
            }
            let alpha: u32 = corners.iter().map(|&i| level[i + 3] as u32).sum();
            out[o + 3] = ((alpha + 2) / 4) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(name: &str, side: u32, rgba: [u8; 4]) -> Arc<Texture> {
        let pixels = rgba.repeat((side * side) as usize);
        Arc::new(Texture::from_rgba(name, side, side, pixels).unwrap())
    }

    #[test]
    fn layers_hold_every_texture_with_a_full_mip_chain() {
        let red = flat("red", 8, [255, 0, 0, 255]);
        let blue = flat("blue", 3, [0, 0, 255, 255]);
        let layers = TextureLayers::new(vec![red.clone(), blue.clone()]);
        assert_eq!(layers.size, 8);
        assert_eq!(layers.levels.len(), 4, "8, 4, 2, 1");
        for (level, data) in layers.levels.iter().enumerate() {
            let side = 8usize >> level;
            assert_eq!(data.len(), 2 * side * side * 4);
            // a flat colour stays that colour at every level
            assert_eq!(&data[..4], &[255, 0, 0, 255]);
            assert_eq!(&data[side * side * 4..side * side * 4 + 4], &[0, 0, 255, 255]);
        }
        assert_eq!(layers.layer_of(&blue), Some(1));
        assert_eq!(layers.layer_of(&flat("other", 2, [0; 4])), None);
    }

    #[test]
    fn mips_average_in_linear_light() {
        // black and white texels average to middle grey in light, 188 encoded (not 128)
        let pixels: Vec<u8> = [[0, 0, 0, 255], [255, 255, 255, 255]].repeat(2).concat();
        let t = Arc::new(Texture::from_rgba("stripes", 2, 2, pixels).unwrap());
        let layers = TextureLayers::new(vec![t]);
        assert_eq!(&layers.levels[1][..4], &[188, 188, 188, 255]);
    }

    #[test]
    fn many_large_textures_are_shrunk_to_the_budget() {
        let big: Vec<Arc<Texture>> =
            (0..10).map(|i| flat(&format!("t{i}"), 200, [10, 20, 30, 255])).collect();
        // 10 layers of 256 with mips are 3.4 MB
        let layers = TextureLayers::within(big, 1 << 20);
        let total: usize = layers.levels.iter().map(Vec::len).sum();
        assert!(total <= 1 << 20, "{total} bytes");
        assert_eq!(layers.size, 128);
        assert_eq!(&layers.levels[0][..4], &[10, 20, 30, 255]);
    }
}
