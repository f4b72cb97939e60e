//! Base colour textures: decoded 8-bit RGBA images with the wrap modes of their sampler, as the
//! importers read them (glTF `baseColorTexture`, MTL `map_Kd`), the preview renderer samples
//! them and the exporter writes them.
//!
//! Pixels stay sRGB-encoded, as they are in the files; whoever lights them decodes them. An
//! image larger than [`MAX_SIZE`] on a side is downscaled when it is decoded, so that a room
//! with many 8K textures still fits in memory (the viewport and the previews never show more
//! detail than that), and a file whose header claims more than [`MAX_DECODED_SIDE`] pixels on a
//! side is refused before anything is decoded. Where the pixels are exactly the file's decoding
//! (it was not downscaled), the file's bytes are kept ([`Texture::encoded`]) so that an export
//! writes the image as it came, not re-encoded.
//!
//! Texture coordinates follow glTF's convention everywhere: `u` to the right, `v` down from the
//! image's first row (OBJ's `vt` has `v` up and is flipped on import).

use glam::Vec2;
use std::sync::Arc;

/// The longest side, in pixels, a texture keeps after decoding; larger images are downscaled
/// to it (aspect kept).
pub const MAX_SIZE: u32 = 2048;

/// The longest side, in pixels, of an image that is decoded at all (its header is read first):
/// 16384 pixels square is 1 GiB of RGBA.
pub const MAX_DECODED_SIDE: u32 = 16_384;

/// An error decoding or encoding a texture; it names the image.
#[derive(Debug, thiserror::Error)]
#[error("{name}: {problem}")]
pub struct TextureError {
    /// The image: a file, or the image's place in a glTF (`image 2 of room.glb`).
    pub name: String,
    /// What is wrong.
    pub problem: String,
}

/// How a texture coordinate outside 0..1 reads the image (glTF's sampler wrap modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Wrap {
    /// The image tiles (glTF's default).
    #[default]
    Repeat,
    /// The edge texels extend outwards (MTL's `-clamp on`).
    ClampToEdge,
    /// The image tiles, every other copy mirrored.
    MirroredRepeat,
}

impl Wrap {
    /// The coordinate `t` (in texels, `size` of them) folded into `0..size` by this mode.
    fn texel(self, t: i64, size: u32) -> u32 {
        let n = size as i64;
        (match self {
            Wrap::Repeat => t.rem_euclid(n),
            Wrap::ClampToEdge => t.clamp(0, n - 1),
            Wrap::MirroredRepeat => {
                let m = t.rem_euclid(2 * n);
                if m < n { m } else { 2 * n - 1 - m }
            }
        }) as u32
    }
}

/// A file's bytes, kept beside its decoded pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Encoded {
    /// `image/png` or `image/jpeg`.
    pub mime_type: &'static str,
    /// The file's bytes.
    pub bytes: Arc<[u8]>,
}

/// A decoded texture: RGBA, 8 bits a channel, sRGB-encoded, rows from the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Where it came from (a file path, or `image 2 of room.glb`), for messages.
    pub name: String,
    /// Width in pixels (at least 1).
    pub width: u32,
    /// Height in pixels (at least 1).
    pub height: u32,
    /// `width * height * 4` bytes.
    pub pixels: Vec<u8>,
    /// The wrap modes along `u` and `v`.
    pub wrap: [Wrap; 2],
    /// The file's bytes when `pixels` are exactly their decoding (PNG and JPEG that were not
    /// downscaled), so that an export can write the image unchanged.
    pub encoded: Option<Encoded>,
}

impl Texture {
    /// A texture of the given pixels (RGBA, sRGB-encoded, rows from the top), wrap `Repeat`.
    pub fn from_rgba(
        name: &str,
        width: u32,
        height: u32,
        pixels: Vec<u8>,
    ) -> Result<Texture, TextureError> {
        let error = |problem: String| TextureError { name: name.to_string(), problem };
        if width == 0 || height == 0 {
            return Err(error(format!("the image is {width} x {height} pixels")));
        }
        if pixels.len() as u64 != width as u64 * height as u64 * 4 {
            return Err(error(format!(
                "{} bytes for {width} x {height} RGBA pixels",
                pixels.len()
            )));
        }
        Ok(Texture {
            name: name.to_string(),
            width,
            height,
            pixels,
            wrap: [Wrap::Repeat; 2],
            encoded: None,
        })
    }

    /// Decodes a PNG or JPEG (the format read from its first bytes), downscaled so that no
    /// side exceeds `max_size`; `name` names it in errors. Wrap modes are `Repeat`.
    pub fn decode(bytes: &[u8], name: &str, max_size: u32) -> Result<Texture, TextureError> {
        let error = |problem: String| TextureError { name: name.to_string(), problem };
        let mime_type = match image::guess_format(bytes) {
            Ok(image::ImageFormat::Png) => "image/png",
            Ok(image::ImageFormat::Jpeg) => "image/jpeg",
            Ok(other) => {
                return Err(error(format!(
                    "{other:?} images are not supported (textures are PNG or JPEG)"
                )));
            }
            Err(_) if bytes.is_empty() => return Err(error("the image is empty".into())),
            Err(_) => return Err(error("not a PNG or JPEG image".into())),
        };
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
        reader.set_format(if mime_type == "image/png" {
            image::ImageFormat::Png
        } else {
            image::ImageFormat::Jpeg
        });
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_DECODED_SIDE);
        limits.max_image_height = Some(MAX_DECODED_SIDE);
        limits.max_alloc = Some(2 << 30);
        reader.limits(limits);
        let decoded = reader.decode().map_err(|e| match e {
            image::ImageError::Limits(_) => error(format!(
                "the image is larger than {MAX_DECODED_SIDE} pixels on a side; refusing to decode it"
            )),
            e => error(format!("the image does not decode: {e}")),
        })?;
        let rgba = decoded.into_rgba8();
        let (w, h) = rgba.dimensions();
        let mut texture = Texture::from_rgba(name, w, h, rgba.into_raw())?;
        let max_size = max_size.max(1);
        if w > max_size || h > max_size {
            let scale = max_size as f64 / w.max(h) as f64;
            let (nw, nh) = (
                ((w as f64 * scale).round() as u32).clamp(1, max_size),
                ((h as f64 * scale).round() as u32).clamp(1, max_size),
            );
            texture.pixels = texture.resized(nw, nh);
            texture.width = nw;
            texture.height = nh;
        } else {
            texture.encoded = Some(Encoded { mime_type, bytes: bytes.into() });
        }
        Ok(texture)
    }

    /// Reads and decodes an image file ([`Texture::decode`]); errors name the file.
    pub fn read(path: &std::path::Path, max_size: u32) -> Result<Texture, TextureError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| TextureError {
            name: name.clone(),
            problem: format!("cannot read it: {e}"),
        })?;
        Texture::decode(&bytes, &name, max_size)
    }

    /// The pixels resampled to `width` x `height` (a triangle filter, in the encoded values),
    /// RGBA rows from the top.
    pub fn resized(&self, width: u32, height: u32) -> Vec<u8> {
        let (width, height) = (width.max(1), height.max(1));
        if (width, height) == (self.width, self.height) {
            return self.pixels.clone();
        }
        let Some(img) = image::RgbaImage::from_raw(self.width, self.height, self.pixels.clone())
        else {
            return vec![0; width as usize * height as usize * 4];
        };
        image::imageops::resize(&img, width, height, image::imageops::FilterType::Triangle)
            .into_raw()
    }

    /// The texel at column `x`, row `y`, wrapped by the texture's modes.
    pub fn texel(&self, x: i64, y: i64) -> [u8; 4] {
        let x = self.wrap[0].texel(x, self.width) as usize;
        let y = self.wrap[1].texel(y, self.height) as usize;
        let i = (y * self.width as usize + x) * 4;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2], self.pixels[i + 3]]
    }

    /// The colour at texture coordinate `uv` (glTF's convention), bilinear between the four
    /// nearest texels in the encoded values, wrapped by the texture's modes. A non-finite
    /// coordinate reads the first texel.
    pub fn sample(&self, uv: Vec2) -> [u8; 4] {
        if !uv.is_finite() {
            return self.texel(0, 0);
        }
        // texel centres at half-integers; far-off coordinates are folded first (a repeat
        // of 1e9 tiles is the same texel, and the casts below stay exact)
        let fold = |t: f32, wrap: Wrap| match wrap {
            Wrap::Repeat => t.rem_euclid(1.0),
            Wrap::MirroredRepeat => t.rem_euclid(2.0),
            Wrap::ClampToEdge => t.clamp(-1.0, 2.0),
        };
        let x = fold(uv.x, self.wrap[0]) * self.width as f32 - 0.5;
        let y = fold(uv.y, self.wrap[1]) * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let [a, b, c, d] =
            [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(dx, dy)| self.texel(x0 + dx, y0 + dy));
        let mut out = [0u8; 4];
        for k in 0..4 {
            let top = a[k] as f32 * (1.0 - fx) + b[k] as f32 * fx;
            let bottom = c[k] as f32 * (1.0 - fx) + d[k] as f32 * fx;
            out[k] = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
        }
        out
    }

    /// The image as a file an export can embed: the file's own bytes when they were kept
    /// ([`Texture::encoded`]), else the pixels encoded as PNG.
    pub fn file_bytes(&self) -> Result<Encoded, TextureError> {
        if let Some(e) = &self.encoded {
            return Ok(e.clone());
        }
        let mut out = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut out),
            &self.pixels,
            self.width,
            self.height,
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| TextureError {
            name: self.name.clone(),
            problem: format!("the image does not encode as PNG: {e}"),
        })?;
        Ok(Encoded { mime_type: "image/png", bytes: out.into() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        // red, blue / blue, red
        let px = [[255, 0, 0, 255], [0, 0, 255, 255], [0, 0, 255, 255], [255, 0, 0, 255]];
        Texture::from_rgba("checker", 2, 2, px.concat()).unwrap()
    }

    #[test]
    fn wrap_modes_fold_texels_as_gltf_samplers_do() {
        assert_eq!([-1, 0, 3, 4].map(|t| Wrap::Repeat.texel(t, 3)), [2, 0, 0, 1]);
        assert_eq!([-1, 0, 3, 9].map(|t| Wrap::ClampToEdge.texel(t, 3)), [0, 0, 2, 2]);
        assert_eq!([-1, 2, 3, 5, 6].map(|t| Wrap::MirroredRepeat.texel(t, 3)), [0, 2, 2, 0, 0]);
    }

    #[test]
    fn sampling_at_texel_centres_gives_the_texels_and_repeats() {
        let t = checker();
        assert_eq!(t.sample(Vec2::new(0.25, 0.25)), [255, 0, 0, 255]);
        assert_eq!(t.sample(Vec2::new(0.75, 0.25)), [0, 0, 255, 255]);
        assert_eq!(t.sample(Vec2::new(1.75, -0.75)), [0, 0, 255, 255]);
        assert_eq!(t.sample(Vec2::new(f32::NAN, 0.0)), [255, 0, 0, 255]);
        // halfway between the red and the blue texel of a row
        let mid = t.sample(Vec2::new(0.5, 0.25));
        assert!(mid[0] > 100 && mid[2] > 100, "{mid:?}");
    }

    #[test]
    fn png_round_trips_and_large_images_are_downscaled() {
        let t = checker();
        let png = t.file_bytes().unwrap();
        assert_eq!(png.mime_type, "image/png");
        let back = Texture::decode(&png.bytes, "back", MAX_SIZE).unwrap();
        assert_eq!(back.pixels, t.pixels);
        assert_eq!(back.encoded.as_ref().map(|e| e.bytes.clone()), Some(png.bytes.clone()));
        let big = Texture::from_rgba("big", 64, 32, vec![128; 64 * 32 * 4]).unwrap();
        let png = big.file_bytes().unwrap();
        let small = Texture::decode(&png.bytes, "small", 16).unwrap();
        assert_eq!((small.width, small.height), (16, 8));
        assert!(small.encoded.is_none(), "a downscaled image is not its file");
        assert!(small.pixels.iter().all(|&p| p == 128));
    }

    #[test]
    fn bad_bytes_are_errors_naming_the_image() {
        for bytes in [&b""[..], b"not an image", b"\x89PNG\r\n\x1a\nbroken"] {
            let e = Texture::decode(bytes, "wood.png", MAX_SIZE).unwrap_err();
            assert!(e.to_string().starts_with("wood.png: "), "{e}");
        }
        assert!(Texture::from_rgba("x", 2, 2, vec![0; 3]).is_err());
        assert!(Texture::from_rgba("x", 0, 2, Vec::new()).is_err());
    }
}
