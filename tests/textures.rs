//! Base colour textures end to end: glTF (in a GLB's buffer, in a data URI, in a file beside
//! the scene) and OBJ/MTL `map_Kd` imported with their texture coordinates; a missing or broken
//! image is a warning naming it; the preview renderer and `posa populate --preview` show the
//! texture's colours; an export keeps the textures, passes the Khronos validator and reads back
//! with the same pixels.

use base64::Engine;
use glam::{Vec2, Vec3};
use posa::scene::{ImportOptions, Scene};
use posa::texture::Wrap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

const RED: [u8; 4] = [255, 0, 0, 255];
const BLUE: [u8; 4] = [0, 0, 255, 255];

/// An 8 x 8 checker of 4 x 4 red and blue squares, red at the top left (squares of several
/// texels, so that bilinear filtering leaves most of each square its colour).
fn checker_pixels() -> Vec<u8> {
    (0..64).flat_map(|i| if (i % 8 < 4) == (i / 8 < 4) { RED } else { BLUE }).collect()
}

/// [`checker_pixels`] as PNG bytes.
fn checker_png() -> Vec<u8> {
    let img = image::RgbaImage::from_raw(8, 8, checker_pixels()).unwrap();
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
    out
}

/// A room as OBJ + MTL + PNG in `dir`: a 4 m floor textured with the checker (the `map_Kd`
/// behind options, its file name with a space and in another case than on disk), repeated four
/// times across; a box whose texture is missing and a box whose texture is not an image.
fn obj_room(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("my checker.png"), checker_png()).unwrap();
    std::fs::write(dir.join("broken.png"), b"\x89PNG\r\n\x1a\n not really").unwrap();
    std::fs::write(
        dir.join("room.mtl"),
        "newmtl floor_checker\nKd 1 1 1\nmap_Kd -s 1 1 1 -bm 1 My Checker.PNG\n\
         newmtl lost\nKd 0.2 0.6 0.2\nmap_Kd textures/nowhere.png\n\
         newmtl garbled\nKd 0.6 0.2 0.2\nmap_kd broken.png\n",
    )
    .unwrap();
    let mut obj = String::from("mtllib room.mtl\n");
    for p in [[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]] {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]] {
        obj += &format!("vt {} {}\n", t[0], t[1]);
    }
    obj += "o floor\nusemtl floor_checker\nf 1/1 3/3 2/2\nf 1/1 4/4 3/3\n";
    // two boxes standing on the floor, 1 m wide and 0.7 m high
    for (k, (name, mat, x)) in
        [("box_a", "lost", -1.0f32), ("box_b", "garbled", 1.0)].iter().enumerate()
    {
        let base = 5 + 8 * k;
        for i in 0..8 {
            let (dx, dy, dz) = (i & 1, (i >> 1) & 1, (i >> 2) & 1);
            obj += &format!("v {} {} {}\n", x - 0.5 + dx as f32, 0.7 * dy as f32, -0.5 + dz as f32);
        }
        obj += &format!("o {name}\nusemtl {mat}\n");
        let quads =
            [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        for q in quads {
            let [a, b, c, d] = q.map(|i| i + base);
            obj += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
        }
    }
    let path = dir.join("room.obj");
    std::fs::write(&path, obj).unwrap();
    path
}

fn import(path: &Path) -> Scene {
    Scene::import(path, &ImportOptions { scale: Some(1.0), ..Default::default() }).unwrap()
}

fn part(scene: &Scene, name: &str) -> usize {
    scene.parts.iter().position(|p| p.name == name).unwrap_or_else(|| panic!("no part {name}"))
}

/// The texture coordinate of the vertex at `at` among `part`'s.
fn uv_at(scene: &Scene, part: usize, at: Vec3) -> Vec2 {
    let (t, _) = scene
        .triangle_part
        .iter()
        .enumerate()
        .find(|(t, p)| {
            **p as usize == part
                && scene.triangles[*t]
                    .iter()
                    .any(|&i| scene.vertices[i as usize].distance(at) < 1e-5)
        })
        .expect("a triangle there");
    let i = scene.triangles[t].iter().find(|&&i| scene.vertices[i as usize].distance(at) < 1e-5);
    scene.uvs[*i.unwrap() as usize]
}

#[test]
fn obj_map_kd_textures_import_with_flipped_coordinates_and_broken_ones_warn() {
    let dir = tempfile::tempdir().unwrap();
    let scene = import(&obj_room(dir.path()));
    assert_eq!(scene.uvs.len(), scene.vertices.len());
    let floor = part(&scene, "floor");
    let t = scene.part_texture(floor).expect("the floor has its texture");
    assert_eq!((t.width, t.height), (8, 8));
    assert_eq!(t.pixels, checker_pixels());
    assert_eq!(t.wrap, [Wrap::Repeat; 2]);
    assert_eq!(scene.parts[floor].base_color, [1.0; 4]);
    // OBJ's v runs up the image, glTF's down
    assert_eq!(uv_at(&scene, floor, Vec3::new(-2.0, 0.0, -2.0)), Vec2::new(0.0, 1.0));
    assert_eq!(uv_at(&scene, floor, Vec3::new(2.0, 0.0, 2.0)), Vec2::new(4.0, -3.0));
    // the missing and the broken texture: warnings naming them, the parts in their colours
    let warnings = scene.warnings.join("\n");
    assert!(
        warnings.contains("textures/nowhere.png") && warnings.contains("not found"),
        "{warnings}"
    );
    assert!(warnings.contains("broken.png") && warnings.contains("does not decode"), "{warnings}");
    for (name, color) in [("box_a", [0.2, 0.6, 0.2, 1.0]), ("box_b", [0.6, 0.2, 0.2, 1.0])] {
        let p = part(&scene, name);
        assert!(scene.part_texture(p).is_none(), "{name}");
        assert_eq!(scene.parts[p].base_color, color, "{name}");
    }
}

/// A GLB of one JSON chunk and one binary chunk.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut text = serde_json::to_vec(json).unwrap();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + text.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// A glTF of one textured quad (a 2 m floor, texture coordinates 0..2), its base colour factor
/// half red, its sampler clamping along u and mirroring along v, its image `image`; the quad's
/// data comes first in the buffer `bin`, which is returned with the JSON.
fn gltf_quad(image: serde_json::Value, image_bytes: Option<&[u8]>) -> (serde_json::Value, Vec<u8>) {
    let positions: [[f32; 3]; 4] =
        [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]];
    let uvs: [[f32; 2]; 4] = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
    let indices: [u32; 6] = [0, 2, 1, 0, 3, 2];
    let mut bin = Vec::new();
    bin.extend_from_slice(bytemuck::cast_slice(&positions));
    bin.extend_from_slice(bytemuck::cast_slice(&uvs));
    bin.extend_from_slice(bytemuck::cast_slice(&indices));
    let mut views = vec![
        serde_json::json!({"buffer": 0, "byteOffset": 0, "byteLength": 48}),
        serde_json::json!({"buffer": 0, "byteOffset": 48, "byteLength": 32}),
        serde_json::json!({"buffer": 0, "byteOffset": 80, "byteLength": 24}),
    ];
    if let Some(bytes) = image_bytes {
        views.push(
            serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}),
        );
        bin.extend_from_slice(bytes);
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "floor", "mesh": 0}],
        "meshes": [{"name": "floor", "primitives": [{
            "attributes": {"POSITION": 0, "TEXCOORD_0": 1},
            "indices": 2,
            "material": 0
        }]}],
        "materials": [{"name": "checker", "pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 1.0, 1.0, 1.0],
            "baseColorTexture": {"index": 0}
        }}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 33071, "wrapT": 33648}],
        "images": [image],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": 6, "type": "SCALAR"}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    (json, bin)
}

/// Writes `json` as a `.gltf` with its buffer embedded as a data URI.
fn write_gltf(path: &Path, mut json: serde_json::Value, bin: &[u8]) {
    let b64 = base64::engine::general_purpose::STANDARD.encode(bin);
    json["buffers"][0]["uri"] = format!("data:application/octet-stream;base64,{b64}").into();
    std::fs::write(path, serde_json::to_vec(&json).unwrap()).unwrap();
}

#[test]
fn gltf_textures_import_from_buffer_views_data_uris_and_files_beside_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let png = checker_png();
    // in the GLB's binary chunk
    let (json, bin) =
        gltf_quad(serde_json::json!({"bufferView": 3, "mimeType": "image/png"}), Some(&png));
    let in_glb = dir.path().join("in buffer.glb");
    std::fs::write(&in_glb, glb(&json, &bin)).unwrap();
    // a data URI
    let b64 = base64::engine::general_purpose::STANDARD.encode(&png);
    let (json, bin) =
        gltf_quad(serde_json::json!({"uri": format!("data:image/png;base64,{b64}")}), None);
    let in_uri = dir.path().join("data uri.gltf");
    write_gltf(&in_uri, json, &bin);
    // a file in a folder beside the scene, its name percent-encoded
    std::fs::create_dir(dir.path().join("tex dir")).unwrap();
    std::fs::write(dir.path().join("tex dir/checker.png"), &png).unwrap();
    let (json, bin) = gltf_quad(serde_json::json!({"uri": "tex%20dir/checker.png"}), None);
    let in_file = dir.path().join("file.gltf");
    write_gltf(&in_file, json, &bin);
    for path in [in_glb, in_uri, in_file] {
        let scene = import(&path);
        let t = scene.part_texture(0).unwrap_or_else(|| panic!("{}: no texture", path.display()));
        assert_eq!(t.pixels, checker_pixels(), "{}", path.display());
        assert_eq!(t.wrap, [Wrap::ClampToEdge, Wrap::MirroredRepeat]);
        assert_eq!(scene.parts[0].base_color, [0.5, 1.0, 1.0, 1.0]);
        // TEXCOORD_0 as it is: glTF's convention is the scene's
        assert_eq!(uv_at(&scene, 0, Vec3::new(1.0, 0.0, 1.0)), Vec2::new(2.0, 2.0));
        assert!(!scene.warnings.iter().any(|w| w.contains("texture")), "{:?}", scene.warnings);
    }
}

#[test]
fn a_gltf_texture_that_cannot_be_read_is_a_warning_naming_it_and_the_scene_opens() {
    let dir = tempfile::tempdir().unwrap();
    let (json, bin) = gltf_quad(serde_json::json!({"uri": "gone/wood.png"}), None);
    let missing = dir.path().join("missing.gltf");
    write_gltf(&missing, json, &bin);
    let (json, bin) =
        gltf_quad(serde_json::json!({"bufferView": 3, "mimeType": "image/png"}), Some(b"garbage!"));
    let garbled = dir.path().join("garbled.glb");
    std::fs::write(&garbled, glb(&json, &bin)).unwrap();
    for (path, names) in [(missing, "gone/wood.png"), (garbled, "image 0 of garbled.glb")] {
        let scene = import(&path);
        assert!(scene.part_texture(0).is_none());
        assert_eq!(scene.parts[0].base_color, [0.5, 1.0, 1.0, 1.0]);
        let w = scene.warnings.join("\n");
        assert!(w.contains(names) && w.contains("base colour"), "{}: {w}", path.display());
    }
    // a texture that names an image the file does not have is refused, naming it
    let (mut json, bin) = gltf_quad(serde_json::json!({"uri": "a.png"}), None);
    json["textures"][0]["source"] = 7.into();
    let bad = dir.path().join("bad.gltf");
    write_gltf(&bad, json, &bin);
    let e = Scene::import(&bad, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("bad.gltf") && e.contains("texture 0") && e.contains("image 7"), "{e}");
}

/// How many pixels of `img` are clearly red and clearly blue.
fn red_and_blue(img: &image::RgbImage) -> (usize, usize) {
    let red = img.pixels().filter(|p| p[0] > 120 && p[2] < 60).count();
    let blue = img.pixels().filter(|p| p[2] > 120 && p[0] < 60).count();
    (red, blue)
}

#[test]
fn the_preview_renderer_shows_both_colours_of_a_checker_texture() {
    use posa::render::{FaceTextures, PreviewMesh, ViewDir, linear_to_srgb8, render_mesh};
    let dir = tempfile::tempdir().unwrap();
    let scene = import(&obj_room(dir.path()));
    let floor = part(&scene, "floor");
    let texture = scene.part_texture(floor).unwrap();
    let face_texture: Vec<Option<u32>> =
        scene.triangle_part.iter().map(|&p| (p as usize == floor).then_some(0)).collect();
    let colors: Vec<[u8; 3]> = vec![linear_to_srgb8([1.0; 4]); scene.vertices.len()];
    let textures = [&**texture];
    let mesh = PreviewMesh {
        vertices: &scene.vertices,
        faces: &scene.triangles,
        colors: Some(&colors),
        textures: Some(FaceTextures {
            uvs: &scene.uvs,
            face_texture: &face_texture,
            textures: &textures,
        }),
    };
    let img = render_mesh(&mesh, &[ViewDir::Top], 200, false);
    let (red, blue) = red_and_blue(&img);
    // the floor is most of the picture, half of each colour (the boxes hide some)
    assert!(red > 8000 && blue > 8000, "{red} red, {blue} blue pixels");
    // untextured, the same mesh is white
    let plain = render_mesh(&PreviewMesh { textures: None, ..mesh }, &[ViewDir::Top], 200, false);
    assert_eq!(red_and_blue(&plain), (0, 0));
}

/// Runs the Khronos validator on `files`; `false` when it is not installed (outside CI).
fn validate(files: &[PathBuf]) -> bool {
    common::validate_gltf(files)
}

#[test]
fn an_export_keeps_the_textures_with_the_same_pixels_and_passes_the_validator() {
    use posa::export::{Populated, read_exported, write_populated};
    let dir = tempfile::tempdir().unwrap();
    let scene = import(&obj_room(dir.path()));
    let floor = part(&scene, "floor");
    let original = scene.part_texture(floor).unwrap().clone();
    let out = tempfile::tempdir().unwrap();
    let files = [out.path().join("room.glb"), out.path().join("room.gltf")];
    for f in &files {
        write_populated(
            f,
            &Populated { scene: Some(&scene), bodies: &[], body_textures: &[], body_skins: &[] },
        )
        .unwrap();
        let back = import(f);
        let p = part(&back, "floor");
        let t = back.part_texture(p).unwrap_or_else(|| panic!("{}: no texture", f.display()));
        assert_eq!((t.width, t.height, &t.pixels), (8, 8, &original.pixels), "{}", f.display());
        assert_eq!(t.wrap, original.wrap);
        for corner in [Vec3::new(-2.0, 0.0, -2.0), Vec3::new(2.0, 0.0, 2.0)] {
            assert_eq!(uv_at(&back, p, corner), uv_at(&scene, floor, corner), "{}", f.display());
        }
        // the boxes had no texture and have none
        assert!(back.part_texture(part(&back, "box_a")).is_none());
        // read back as an export: the floor's node has the texture and its coordinates
        let e = read_exported(f).unwrap();
        let node = e.scene_parts().find(|n| n.name == "floor").unwrap();
        assert_eq!(node.texture.as_ref().map(|t| &t.pixels), Some(&original.pixels));
        assert_eq!(node.uvs.len(), node.vertex_count);
        assert!(e.scene_parts().filter(|n| n.name != "floor").all(|n| n.texture.is_none()));
    }
    validate(&files);
}

#[test]
fn populate_previews_and_exports_a_textured_room() {
    let dir = tempfile::tempdir().unwrap();
    let room = obj_room(dir.path());
    let (out, png) = (dir.path().join("populated.glb"), dir.path().join("preview.png"));
    let o = Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["populate", room.to_str().unwrap(), "--poses", "stand_arms_down", "--seed", "0"])
        .args(["--out", out.to_str().unwrap(), "--preview", png.to_str().unwrap()])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("nowhere.png") && stderr.contains("broken.png"), "{stderr}");
    let (red, blue) = red_and_blue(&image::open(&png).unwrap().to_rgb8());
    assert!(red > 2000 && blue > 2000, "{red} red, {blue} blue pixels");
    let back = import(&out);
    assert!(back.part_texture(part(&back, "floor")).is_some());
    validate(&[out]);
    // `scene info` says what was textured and names what was not
    let o = Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["scene", "info", room.to_str().unwrap()])
        .output()
        .expect("runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("textures:  1 image(s) on 1 part(s)"), "{stdout}");
    assert!(stderr.contains("nowhere.png") && stderr.contains("broken.png"), "{stderr}");
}

/// A textured clothed scan (OBJ + MTL `map_Kd`, one image under every triangle) placed with
/// `posa populate --scan` keeps its texture in the export, with the same pixels, and the file
/// passes the validator.
#[test]
fn a_textured_scan_keeps_its_texture_in_the_export() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("skin.png"), checker_png()).unwrap();
    std::fs::write(dir.path().join("coat.mtl"), "newmtl cloth\nKd 1 1 1\nmap_Kd skin.png\n")
        .unwrap();
    // a 40 cm box around the proxy's pelvis, every face textured
    let mut obj = String::from("mtllib coat.mtl\nusemtl cloth\n");
    for k in 0..8 {
        let x = if k & 1 == 0 { -0.2 } else { 0.2 };
        let y = if k & 2 == 0 { 0.7 } else { 1.1 };
        let z = if k & 4 == 0 { -0.2 } else { 0.2 };
        obj += &format!("v {x} {y} {z}\nvt {} {}\n", (k & 1) as f32, ((k >> 1) & 1) as f32);
    }
    for f in [[1, 2, 4], [1, 4, 3], [5, 7, 8], [5, 8, 6], [1, 5, 6], [1, 6, 2]] {
        obj += &format!("f {0}/{0} {1}/{1} {2}/{2}\n", f[0], f[1], f[2]);
    }
    for f in [[3, 4, 8], [3, 8, 7], [1, 3, 7], [1, 7, 5], [2, 6, 8], [2, 8, 4]] {
        obj += &format!("f {0}/{0} {1}/{1} {2}/{2}\n", f[0], f[1], f[2]);
    }
    let scan = dir.path().join("coat.obj");
    std::fs::write(&scan, obj).unwrap();
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
    let out = dir.path().join("with_scan.glb");
    let o = Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["populate", room, "--poses", "stand_arms_down", "--scan"])
        .arg(&scan)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = posa::export::read_exported(&out).unwrap();
    let people: Vec<_> = back.bodies().collect();
    assert_eq!(people.len(), 1);
    let t = people[0].texture.as_ref().expect("the scan's texture is kept");
    assert_eq!((t.width, t.height), (8, 8));
    assert_eq!(t.pixels, checker_pixels());
    assert_eq!(people[0].uvs.len(), people[0].vertex_count);
    validate(&[out]);
}
