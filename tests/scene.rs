//! Scene import with semantics (OBJ, glTF), frame options and warnings, bad input, and the BVH
//! against brute force.

use glam::{Vec3, Vec3A};
use posa::bvh::{TriangleBvh, closest_on_triangle};
use posa::scene::labels::{CLASSES, class_id};
use posa::scene::{FrameApplied, ImportOptions, LabelSource, Scene, UpAxis};
use std::path::Path;

const ROOM_OBJ: &str = "mtllib room.mtl
o floor_main
v 0 0 0
v 4 0 0
v 4 0 3
v 0 0 3
usemtl wood
f 1 3 2
f 1 4 3
o Couch_01
v 1 0 1
v 2 0 1
v 2 0.5 1
v 1 0.5 1
usemtl fabric
f 5 6 7 8
o mesh_17
v 3 0 0
v 3.5 0 0
v 3.5 1 0
f 9 10 11
";

const ROOM_MTL: &str = "newmtl wood
Kd 0.6 0.4 0.2
newmtl fabric
Kd 0.2 0.3 0.8
";

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn label_of(scene: &Scene, part: &str) -> &'static str {
    let p = scene.parts.iter().find(|p| p.name == part).unwrap_or_else(|| panic!("no part {part}"));
    CLASSES[p.label as usize]
}

#[test]
fn obj_parts_label_themselves_from_names() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "room.mtl", ROOM_MTL);
    let obj = write(dir.path(), "room.obj", ROOM_OBJ);
    let scene = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert_eq!(scene.parts.len(), 3);
    assert_eq!(scene.triangles.len(), 2 + 2 + 1);
    assert_eq!(label_of(&scene, "floor_main"), "floor");
    assert_eq!(label_of(&scene, "Couch_01"), "sofa");
    assert_eq!(label_of(&scene, "mesh_17"), "unlabeled");
    let couch = scene.parts.iter().find(|p| p.name == "Couch_01").unwrap();
    assert_eq!(couch.names, vec!["Couch_01".to_string(), "fabric".to_string()]);
    assert!((couch.base_color[2] - 0.8).abs() < 1e-6);
    assert!(matches!(&couch.label_source, LabelSource::Name { synonym, .. } if synonym == "couch"));
    assert!(
        scene.warnings.iter().any(|w| w.contains("unlabeled") && w.contains("mesh_17")),
        "{:?}",
        scene.warnings
    );
    // painting a label by hand
    let mut scene = scene;
    let i = scene.parts.iter().position(|p| p.name == "mesh_17").unwrap();
    scene.set_part_label(i, class_id("cabinet").unwrap()).unwrap();
    assert_eq!(label_of(&scene, "mesh_17"), "cabinet");
    assert_eq!(scene.parts[i].label_source, LabelSource::Override);
    assert!(scene.set_part_label(i, 42).is_err());
    assert!(scene.set_part_label(99, 1).is_err());
}

#[test]
fn missing_mtl_warns_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "room.obj", ROOM_OBJ);
    let scene = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert_eq!(scene.triangles.len(), 5);
    assert!(
        scene.warnings.iter().any(|w| w.contains("materials not loaded")),
        "{:?}",
        scene.warnings
    );
}

#[test]
fn z_up_and_centimetres_given_convert_once_and_warn_when_they_look_wrong() {
    let dir = tempfile::tempdir().unwrap();
    // a 400 x 300 cm floor in the XY plane (z-up, centimetres): a floor alone could as well be a
    // wall, so its axes are not turned; its units are detected
    let obj = write(
        dir.path(),
        "zup.obj",
        "o floor\nv 0 0 0\nv 400 0 0\nv 400 300 0\nv 0 300 0\nf 1 2 3\nf 1 3 4\n",
    );
    let raw = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert!(raw.warnings.iter().any(|w| w.contains("--up z")), "{:?}", raw.warnings);
    assert!(raw.warnings.iter().any(|w| w.contains("detected centimetres")), "{:?}", raw.warnings);
    assert_eq!(
        raw.frame,
        FrameApplied { up: UpAxis::Y, scale: 0.01, up_detected: true, scale_detected: true }
    );
    let kept = ImportOptions { up: Some(UpAxis::Y), scale: Some(1.0), ..Default::default() };
    let raw = Scene::import(&obj, &kept).unwrap();
    assert!(raw.warnings.iter().any(|w| w.contains("--scale 0.01")), "{:?}", raw.warnings);
    let opts = ImportOptions { up: Some(UpAxis::Z), scale: Some(0.01), ..Default::default() };
    let s = Scene::import(&obj, &opts).unwrap();
    let (lo, hi) = s.bounds();
    assert!((hi - lo - Vec3::new(4.0, 0.0, 3.0)).length() < 1e-5, "{lo} {hi}");
    assert!(
        s.warnings.iter().all(|w| !w.contains("--up") && !w.contains("--scale")),
        "{:?}",
        s.warnings
    );
    assert_eq!(
        s.frame,
        FrameApplied { up: UpAxis::Z, scale: 0.01, up_detected: false, scale_detected: false }
    );
}

/// OBJ text written part by part (`o`, `g`, `usemtl`), every vertex through `map` (a change of
/// units or axes).
struct Obj {
    text: String,
    vertices: usize,
    map: Box<dyn Fn(Vec3) -> Vec3>,
}

impl Obj {
    fn new(map: impl Fn(Vec3) -> Vec3 + 'static) -> Obj {
        Obj { text: String::new(), vertices: 0, map: Box::new(map) }
    }

    /// Starts an object (`o name`) drawn with `material`.
    fn part(&mut self, name: &str, material: Option<&str>) -> &mut Obj {
        self.line(&format!("o {name}"));
        if let Some(m) = material {
            self.line(&format!("usemtl {m}"));
        }
        self
    }

    fn line(&mut self, l: &str) {
        self.text.push_str(l);
        self.text.push('\n');
    }

    fn quad(&mut self, corners: [[f32; 3]; 4]) -> &mut Obj {
        for c in corners {
            let v = (self.map)(Vec3::from(c));
            self.line(&format!("v {} {} {}", v.x, v.y, v.z));
        }
        let i = self.vertices;
        self.line(&format!("f {} {} {} {}", i + 1, i + 2, i + 3, i + 4));
        self.vertices += 4;
        self
    }

    /// A closed box between two corners.
    fn cuboid(&mut self, lo: [f32; 3], hi: [f32; 3]) -> &mut Obj {
        let [a, b] = [lo, hi];
        let p = |x: bool, y: bool, z: bool| {
            [if x { b[0] } else { a[0] }, if y { b[1] } else { a[1] }, if z { b[2] } else { a[2] }]
        };
        let (f, t) = (false, true);
        self.quad([p(f, f, f), p(t, f, f), p(t, f, t), p(f, f, t)]);
        self.quad([p(f, t, f), p(f, t, t), p(t, t, t), p(t, t, f)]);
        self.quad([p(f, f, f), p(f, t, f), p(t, t, f), p(t, f, f)]);
        self.quad([p(f, f, t), p(t, f, t), p(t, t, t), p(f, t, t)]);
        self.quad([p(f, f, f), p(f, f, t), p(f, t, t), p(f, t, f)]);
        self.quad([p(t, f, f), p(t, t, f), p(t, t, t), p(t, f, t)])
    }
}

/// A furnished 6 x 2.6 x 4.5 m room (metres, y-up) with its ceiling when `closed`, through `map`.
fn room_obj(closed: bool, map: impl Fn(Vec3) -> Vec3 + 'static) -> String {
    let (w, h, d) = (6.0, 2.6, 4.5);
    let mut o = Obj::new(map);
    o.part("floor", None).quad([[0.0, 0.0, 0.0], [0.0, 0.0, d], [w, 0.0, d], [w, 0.0, 0.0]]);
    if closed {
        o.part("ceiling", None).quad([[0.0, h, 0.0], [w, h, 0.0], [w, h, d], [0.0, h, d]]);
    }
    o.part("wall_north", None).quad([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]]);
    o.part("wall_south", None).quad([[0.0, 0.0, d], [0.0, h, d], [w, h, d], [w, 0.0, d]]);
    o.part("wall_west", None).quad([[0.0, 0.0, 0.0], [0.0, h, 0.0], [0.0, h, d], [0.0, 0.0, d]]);
    o.part("wall_east", None).quad([[w, 0.0, 0.0], [w, 0.0, d], [w, h, d], [w, h, 0.0]]);
    o.part("bed", None).cuboid([0.2, 0.0, 0.2], [1.8, 0.5, 2.2]);
    o.part("sofa_seat", None).cuboid([3.0, 0.0, 3.5], [5.2, 0.45, 4.3]);
    o.part("sofa_back", None).cuboid([3.0, 0.45, 4.1], [5.2, 0.9, 4.3]);
    o.part("table", None).cuboid([3.5, 0.7, 1.0], [5.0, 0.75, 2.0]);
    o.part("wardrobe", None).cuboid([0.2, 0.0, 3.8], [1.4, 2.2, 4.4]);
    o.text
}

fn bounds_close(s: &Scene, lo: Vec3, hi: Vec3) -> bool {
    let (a, b) = s.bounds();
    (a - lo).length() < 1e-4 && (b - hi).length() < 1e-4
}

fn warned(s: &Scene, words: &[&str]) -> bool {
    s.warnings.iter().any(|w| words.iter().all(|x| w.contains(x)))
}

#[test]
fn centimetres_millimetres_and_z_up_are_detected_applied_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let (lo, hi) = (Vec3::ZERO, Vec3::new(6.0, 2.6, 4.5));
    let z_up = |v: Vec3| Vec3::new(v.x, -v.z, v.y); // the inverse of the import's turn
    let import = |name: &str, text: String, options: &ImportOptions| {
        Scene::import(&write(dir.path(), name, &text), options).unwrap()
    };
    let detect = ImportOptions::default();
    for closed in [false, true] {
        let metric = import("m.obj", room_obj(closed, |v| v), &detect);
        assert_eq!(
            metric.frame,
            FrameApplied { up_detected: true, scale_detected: true, ..Default::default() }
        );
        assert!(bounds_close(&metric, lo, hi));
        assert!(!warned(&metric, &["detected"]), "{:?}", metric.warnings);

        let cm = import("cm.obj", room_obj(closed, |v| v * 100.0), &detect);
        assert_eq!((cm.frame.up, cm.frame.scale), (UpAxis::Y, 0.01));
        assert!(bounds_close(&cm, lo, hi), "{:?}", cm.bounds());
        assert!(
            warned(&cm, &["detected centimetres", "scaled by 0.01", "--scale 1"]),
            "{:?}",
            cm.warnings
        );
        assert_eq!(label_of(&cm, "bed"), "bed");

        let mm = import("mm.obj", room_obj(closed, |v| v * 1000.0), &detect);
        assert_eq!((mm.frame.up, mm.frame.scale), (UpAxis::Y, 0.001));
        assert!(bounds_close(&mm, lo, hi), "{:?}", mm.bounds());
        assert!(warned(&mm, &["detected millimetres", "--scale 1"]), "{:?}", mm.warnings);

        let zup = import("z.obj", room_obj(closed, z_up), &detect);
        assert_eq!((zup.frame.up, zup.frame.scale), (UpAxis::Z, 1.0), "closed {closed}");
        assert!(bounds_close(&zup, lo, hi), "{:?}", zup.bounds());
        assert!(warned(&zup, &["detected z-up", "turned to y-up", "--up y"]), "{:?}", zup.warnings);
        assert_eq!(metric.vertices.len(), zup.vertices.len());
        assert!(metric.vertices.iter().zip(&zup.vertices).all(|(a, b)| (*a - *b).length() < 1e-5));

        let both = import("zcm.obj", room_obj(closed, move |v| z_up(v) * 100.0), &detect);
        assert_eq!((both.frame.up, both.frame.scale), (UpAxis::Z, 0.01));
        assert!(bounds_close(&both, lo, hi), "{:?}", both.bounds());

        // what is given is applied as given, and only the rest is detected
        let keep_units = ImportOptions { scale: Some(1.0), ..Default::default() };
        let s = import("cm.obj", room_obj(closed, |v| v * 100.0), &keep_units);
        assert_eq!(
            s.frame,
            FrameApplied { up: UpAxis::Y, scale: 1.0, up_detected: true, scale_detected: false }
        );
        assert!(bounds_close(&s, lo, hi * 100.0));
        assert!(!warned(&s, &["detected"]) && warned(&s, &["--scale 0.01"]), "{:?}", s.warnings);
        let given_axes = ImportOptions { up: Some(UpAxis::Z), ..Default::default() };
        let s = import("zcm.obj", room_obj(closed, move |v| z_up(v) * 100.0), &given_axes);
        assert_eq!(
            s.frame,
            FrameApplied { up: UpAxis::Z, scale: 0.01, up_detected: false, scale_detected: true }
        );
        assert!(bounds_close(&s, lo, hi), "{:?}", s.bounds());
        assert!(!warned(&s, &["detected z-up"]), "{:?}", s.warnings);
        let keep_axes = ImportOptions { up: Some(UpAxis::Y), ..Default::default() };
        let s = import("z.obj", room_obj(closed, z_up), &keep_axes);
        assert_eq!(
            s.frame,
            FrameApplied { up: UpAxis::Y, scale: 1.0, up_detected: false, scale_detected: true }
        );
        assert!(
            bounds_close(&s, Vec3::new(0.0, -4.5, 0.0), Vec3::new(6.0, 0.0, 2.6)),
            "{:?}",
            s.bounds()
        );
        assert!(!warned(&s, &["detected"]), "{:?}", s.warnings);
    }
}

#[test]
fn scenes_plausibly_in_metres_are_never_rescaled_and_furniture_is_read_by_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let import = |name: &str, text: String| {
        Scene::import(&write(dir.path(), name, &text), &ImportOptions::default()).unwrap()
    };
    // a stool 0.45 m tall
    let stool = |k: f32| {
        let mut o = Obj::new(move |v| v * k);
        o.part("stool", None).cuboid([0.0, 0.4, 0.0], [0.4, 0.45, 0.4]);
        for (x, z) in [(0.0, 0.0), (0.35, 0.0), (0.0, 0.35), (0.35, 0.35)] {
            o.cuboid([x, 0.0, z], [x + 0.05, 0.4, z + 0.05]);
        }
        o.text
    };
    // a tall thin box (a wardrobe, a scan's proxy) is not laid down, whichever way it faces
    for (name, hi) in [("box_a", [0.73, 1.65, 0.33]), ("box_b", [0.33, 1.65, 0.73])] {
        let mut o = Obj::new(|v| v);
        o.part(name, None).cuboid([0.0; 3], hi);
        let s = import("box.obj", o.text);
        assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, 1.0), "{name}");
    }
    // nor an empty closet of thick walls, deeper along no axis than it is tall
    let mut o = Obj::new(|v| v);
    o.part("floor", None).cuboid([0.0, -0.1, 0.0], [0.8, 0.0, 0.8]);
    o.part("wall", None).cuboid([-0.1, 0.0, -0.1], [0.9, 2.5, 0.0]);
    o.cuboid([-0.1, 0.0, 0.8], [0.9, 2.5, 0.9]);
    o.cuboid([-0.1, 0.0, 0.0], [0.0, 2.5, 0.8]);
    o.cuboid([0.8, 0.0, 0.0], [0.9, 2.5, 0.8]);
    let s = import("closet.obj", o.text);
    assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, 1.0));
    let s = import("stool.obj", stool(1.0));
    assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, 1.0));
    assert!(!warned(&s, &["detected"]), "{:?}", s.warnings);
    // a chair 0.9 m tall, in centimetres and in millimetres
    let chair = |k: f32| {
        let mut o = Obj::new(move |v| v * k);
        o.part("chair", None).cuboid([0.0, 0.42, 0.0], [0.45, 0.47, 0.45]);
        o.cuboid([0.0, 0.47, 0.4], [0.45, 0.9, 0.45]);
        for (x, z) in [(0.0, 0.0), (0.4, 0.0), (0.0, 0.4), (0.4, 0.4)] {
            o.cuboid([x, 0.0, z], [x + 0.05, 0.42, z + 0.05]);
        }
        o.text
    };
    assert_eq!(import("chair_m.obj", chair(1.0)).frame.scale, 1.0);
    let cm = import("chair_cm.obj", chair(100.0));
    assert_eq!(cm.frame.scale, 0.01);
    assert!(bounds_close(&cm, Vec3::ZERO, Vec3::new(0.45, 0.9, 0.45)), "{:?}", cm.bounds());
    assert_eq!(import("chair_mm.obj", chair(1000.0)).frame.scale, 0.001);
    // a 60 x 40 m floor with 3 m walls, and a 2 m room: metres
    let hall = |w: f32, h: f32, d: f32| {
        let mut o = Obj::new(|v| v);
        o.part("floor", None).quad([[0.0, 0.0, 0.0], [0.0, 0.0, d], [w, 0.0, d], [w, 0.0, 0.0]]);
        o.part("ceiling", None).quad([[0.0, h, 0.0], [w, h, 0.0], [w, h, d], [0.0, h, d]]);
        o.part("wall_a", None).quad([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]]);
        o.part("wall_b", None).quad([[0.0, 0.0, 0.0], [0.0, h, 0.0], [0.0, h, d], [0.0, 0.0, d]]);
        o.text
    };
    for (w, h, d) in [(60.0, 3.0, 40.0), (2.0, 2.0, 2.0), (99.0, 3.0, 1.5)] {
        let s = import("hall.obj", hall(w, h, d));
        assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, 1.0), "{w} x {h} x {d}");
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    }
    // the same 60 x 40 m floor in millimetres
    let s = import("hall_mm.obj", hall(60_000.0, 3000.0, 40_000.0));
    assert_eq!(s.frame.scale, 0.001);
}

#[test]
fn unit_scale_reads_extents() {
    use posa::scene::detect::unit_scale;
    let cases = [
        ((0.45, 0.45), Some(1.0)),
        ((6.0, 2.6), Some(1.0)),
        ((60.0, 3.0), Some(1.0)),
        ((99.0, 29.0), Some(1.0)),
        ((45.0, 90.0), Some(0.01)),      // a chair in cm
        ((220.0, 85.0), Some(0.01)),     // a sofa in cm
        ((600.0, 260.0), Some(0.01)),    // a room in cm
        ((6000.0, 1000.0), Some(0.01)),  // a hall 60 x 10 m in cm
        ((600.0, 0.0), Some(0.01)),      // a floor alone in cm
        ((900.0, 900.0), Some(0.001)),   // a chair in mm
        ((2200.0, 850.0), Some(0.001)),  // a sofa in mm
        ((6000.0, 2600.0), Some(0.001)), // a room in mm
        ((60_000.0, 3000.0), Some(0.001)),
        ((1e7, 1e6), None),
        ((f32::INFINITY, 1.0), None),
    ];
    for ((across, height), want) in cases {
        assert_eq!(unit_scale(across, height), want, "{across} x {height}");
    }
}

#[test]
fn a_standing_person_is_neither_turned_nor_rescaled() {
    use posa::body::{Body, BodyParams, DefaultBody};
    let dir = tempfile::tempdir().unwrap();
    let body = DefaultBody::bundled().unwrap();
    let posed = body.pose(&BodyParams::default()).unwrap();
    for (k, want) in [(1.0, 1.0), (100.0, 0.01)] {
        let mesh = posa::export::MeshExport {
            name: "scan".into(),
            positions: posed.vertices.iter().map(|v| *v * k).collect(),
            triangles: body.faces().to_vec(),
            ..Default::default()
        };
        let p = dir.path().join(format!("scan{k}.obj"));
        posa::export::write_meshes(&p, &[mesh]).unwrap();
        let s = Scene::import(&p, &ImportOptions::default()).unwrap();
        assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, want), "{:?}", s.warnings);
    }
}

#[test]
fn the_demo_room_imports_as_before_and_turned_z_up_it_is_turned_back() {
    let room = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb"));
    let s = Scene::import(room, &ImportOptions::default()).unwrap();
    assert_eq!(
        s.frame,
        FrameApplied { up_detected: true, scale_detected: true, ..Default::default() }
    );
    let given = ImportOptions { up: Some(UpAxis::Y), scale: Some(1.0), ..Default::default() };
    let plain = Scene::import(room, &given).unwrap();
    assert_eq!(s.warnings, plain.warnings);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s.vertices, plain.vertices);
    assert!(s.parts.iter().all(|p| matches!(p.label_source, LabelSource::Name { .. })));

    // written z-up (an OBJ of one object per part), it is read back y-up
    let dir = tempfile::tempdir().unwrap();
    let mut o = Obj::new(|v| Vec3::new(v.x, -v.z, v.y));
    let mut per_part = vec![Vec::new(); s.parts.len()];
    for (t, &p) in s.triangles.iter().zip(&s.triangle_part) {
        per_part[p as usize].push(*t);
    }
    for (part, tris) in s.parts.iter().zip(per_part) {
        o.part(&part.name, None);
        for t in tris {
            for i in t {
                let v = (o.map)(s.vertices[i as usize]);
                o.line(&format!("v {} {} {}", v.x, v.y, v.z));
            }
            let i = o.vertices;
            o.line(&format!("f {} {} {}", i + 1, i + 2, i + 3));
            o.vertices += 3;
        }
    }
    let p = write(dir.path(), "zup_room.obj", &o.text);
    let z = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!((z.frame.up, z.frame.scale), (UpAxis::Z, 1.0), "{:?}", z.warnings);
    assert_eq!(z.bounds(), s.bounds());
    for (a, b) in z.parts.iter().zip(&s.parts) {
        assert_eq!((&a.name, a.label), (&b.name, b.label));
    }
}

#[test]
fn project_import_settings_left_out_are_detected_and_given_ones_kept() {
    use posa::project::{Project, SceneImport};
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.posa.json");
    // a file written before: explicit values, kept
    let old = r#"{"version": 1, "scene": "room.glb", "import": {"up": "z", "scale": 0.01}, "next_id": 1}"#;
    std::fs::write(&file, old).unwrap();
    let p = Project::load(&file).unwrap();
    assert_eq!(p.import, SceneImport { up: Some(UpAxis::Z), scale: Some(0.01) });
    let o = p.import_options();
    assert_eq!((o.up, o.scale), (Some(UpAxis::Z), Some(0.01)));
    // left out, or null: detected
    for import in [r#""import": {},"#, "", r#""import": {"up": null, "scale": null},"#] {
        let text = format!(r#"{{"version": 1, "scene": "room.glb", {import} "next_id": 1}}"#);
        std::fs::write(&file, text).unwrap();
        let p = Project::load(&file).unwrap();
        assert_eq!(p.import, SceneImport::default());
        let o = p.import_options();
        assert_eq!((o.up, o.scale), (None, None));
    }
    // a new project detects both, and saves nothing for them
    let p = Project::new(dir.path().join("room.glb"));
    assert_eq!(p.import, SceneImport { up: None, scale: None });
    p.save(&file).unwrap();
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(doc["import"], serde_json::json!({}));
    let mut p = p;
    p.import.scale = Some(0.001);
    p.save(&file).unwrap();
    assert_eq!(Project::load(&file).unwrap().import, SceneImport { up: None, scale: Some(0.001) });
}

#[test]
fn bad_scene_files_give_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let check = |name: &str, text: &str, words: &[&str]| {
        let p = write(dir.path(), name, text);
        let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        for w in words {
            assert!(e.contains(w), "`{e}` should mention `{w}`");
        }
    };
    check("empty.obj", "", &["no triangles"]);
    check("nan.obj", "o a\nv 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", &["non-finite"]);
    check("oob.obj", "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", &[]);
    check("junk.gltf", "{ not json", &["glTF"]);
    check("scene.stl", "solid x", &["unsupported", ".obj"]);
    let degenerate = write(
        dir.path(),
        "flat.obj",
        "o a\nv 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n",
    );
    let s = Scene::import(&degenerate, &ImportOptions::default()).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert!(s.warnings.iter().any(|w| w.contains("degenerate")));
    let big = ImportOptions { max_triangles: 1, ..Default::default() };
    let p =
        write(dir.path(), "big.obj", "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n");
    let e = Scene::import(&p, &big).unwrap_err().to_string();
    assert!(e.contains("big.obj") && e.contains("refusing"), "{e}");
    // a PLY whose header claims 50 M faces is refused from the header, before any payload is
    // read or allocated (the file itself is a few bytes)
    let huge = write(
        dir.path(),
        "huge.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
         property float y\nproperty float z\nelement face 50000000\n\
         property list uchar int vertex_indices\nend_header\n",
    );
    let e = Scene::import(&huge, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("huge.ply") && e.contains("50000000 faces"), "{e}");
    // found by the fuzzer: 1.66 G vertices with no properties take no bytes, so a parser made
    // them from nothing until memory ran out; and counts the file is too short to hold
    let bare = "ply\nformat binary_little_endian 1.0\nelement vertex 1659873024\nend_header\n";
    let p = write(dir.path(), "bare.ply", bare);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("bare.ply") && e.contains("no x, y, z"), "{e}");
    let p = write(dir.path(), "nothing.ply", &bare.replace("vertex", "edge"));
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("nothing.ply") && e.contains("no properties"), "{e}");
    let short = "ply\nformat ascii 1.0\nelement vertex 40000000\nproperty float x\n\
                 property float y\nproperty float z\nend_header\n0 0 0\n";
    let p = write(dir.path(), "short.ply", short);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("short.ply") && e.contains("truncated"), "{e}");
    let many = short.replace("40000000", "70000000");
    let p = write(dir.path(), "many.ply", &many);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("many.ply") && e.contains("70000000 vertices"), "{e}");
}

fn gltf_json(extensions_required: &str) -> String {
    // a parent node translated by (1, 0, 0) holding a child scaled by 2 with a one-triangle mesh
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extensions_required}
        "scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"name":"group","translation":[1,0,0],"children":[1]}},{{"name":"oak_chair_1","scale":[2,2,2],"mesh":0}}],
        "meshes":[{{"name":"mesh_a","primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
        "materials":[{{"name":"varnish","pbrMetallicRoughness":{{"baseColorFactor":[0.5,0.25,0.1,1]}}}}],
        "buffers":[{{"uri":"tri.bin","byteLength":36}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    )
}

#[test]
fn gltf_nodes_keep_their_transforms_names_and_colours() {
    let dir = tempfile::tempdir().unwrap();
    let tri: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    std::fs::write(dir.path().join("tri.bin"), bytemuck::cast_slice(&tri)).unwrap();
    let p = write(dir.path(), "room.gltf", &gltf_json(""));
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(s.parts.len(), 1);
    assert_eq!(s.parts[0].names, vec!["oak_chair_1", "mesh_a", "varnish"]);
    assert_eq!(label_of(&s, "oak_chair_1"), "chair");
    assert_eq!(s.parts[0].base_color, [0.5, 0.25, 0.1, 1.0]);
    // parent translation then child scale: (1,0,0) -> 1 + 2*1 = 3
    assert!(
        s.vertices.iter().any(|v| (*v - Vec3::new(3.0, 0.0, 0.0)).length() < 1e-6),
        "{:?}",
        s.vertices
    );
    assert!(s.vertices.iter().any(|v| (*v - Vec3::new(1.0, 2.0, 0.0)).length() < 1e-6));

    let p = write(
        dir.path(),
        "draco.gltf",
        &gltf_json(
            r#""extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"],"#,
        ),
    );
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("draco.gltf") && e.contains("KHR_draco_mesh_compression"), "{e}");
}

#[test]
fn our_own_glb_export_imports_back() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bed.glb");
    let mesh = posa::export::MeshExport {
        name: "bed_frame".into(),
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Z, Vec3::new(1.0, 0.0, 1.0)],
        triangles: vec![[0, 2, 1], [1, 2, 3]],
        base_color: [0.3, 0.3, 0.3, 1.0],
        ..Default::default()
    };
    posa::export::write_glb(&p, &[mesh]).unwrap();
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&s, "bed_frame"), "bed");
    assert_eq!(s.triangles.len(), 2);
}

fn lcg(seed: &mut u64) -> f32 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 40) as f32 / (1u64 << 24) as f32
}

fn random_soup(n: usize, seed: u64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut s = seed;
    let mut v = Vec::new();
    let mut t = Vec::new();
    for i in 0..n {
        let c = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 4.0;
        for _ in 0..3 {
            v.push(c + (Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) - 0.5) * 0.3);
        }
        t.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
    }
    (v, t)
}

#[test]
fn nearest_triangle_matches_brute_force() {
    let (v, t) = random_soup(2000, 7);
    let bvh = TriangleBvh::build(&v, &t);
    assert_eq!(bvh.len(), 2000);
    let mut s = 99u64;
    for _ in 0..300 {
        let q = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 5.0 - 0.5;
        let bd = t
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|k| Vec3A::from(v[k as usize]));
                (closest_on_triangle(Vec3A::from(q), a, b, c) - Vec3A::from(q)).length()
            })
            .fold(f32::MAX, f32::min);
        let n = bvh.nearest(q, f32::INFINITY).unwrap();
        assert!((n.distance - bd).abs() < 1e-5, "{} vs {bd}", n.distance);
        assert!((n.point - q).length() - n.distance < 1e-5);
        // a bounded query that cannot reach the mesh finds nothing
        if bd > 1e-4 {
            assert!(bvh.nearest(q, bd * 0.5).is_none());
        }
    }
}

#[test]
fn ray_casts_match_brute_force() {
    let (v, t) = random_soup(1500, 3);
    let bvh = TriangleBvh::build(&v, &t);
    let mut s = 5u64;
    let mut hits = 0;
    for _ in 0..300 {
        let o = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 4.0;
        let d = (Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) - 0.5).normalize();
        // brute force, Moller-Trumbore
        let mut best = f32::INFINITY;
        for tri in &t {
            let [a, b, c] = tri.map(|k| v[k as usize]);
            let (e1, e2) = (b - a, c - a);
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det.abs() < 1e-12 {
                continue;
            }
            let tv = o - a;
            let u = tv.dot(pv) / det;
            let qv = tv.cross(e1);
            let w = d.dot(qv) / det;
            let tt = e2.dot(qv) / det;
            if u >= 0.0 && w >= 0.0 && u + w <= 1.0 && tt > 0.0 && tt < best {
                best = tt;
            }
        }
        match bvh.ray_cast(o, d, 100.0) {
            Some(h) => {
                hits += 1;
                assert!((h.t - best).abs() < 1e-4, "{} vs {best}", h.t);
                assert!((h.point - (o + d * h.t)).length() < 1e-5);
            }
            None => assert!(best.is_infinite(), "missed a hit at {best}"),
        }
    }
    assert!(hits > 30, "{hits}");
    assert!(TriangleBvh::build(&[], &[]).ray_cast(Vec3::ZERO, Vec3::X, 1.0).is_none());
}

const PLY_ASCII: &str = "ply
format ascii 1.0
comment a floor quad and a chair triangle, object ids per face
element vertex 7
property float x
property float y
property float z
element face 2
property list uchar int vertex_indices
property int object_id
end_header
0 0 0
2 0 0
2 0 2
0 0 2
1 0 1
1.5 0 1
1 0.5 1
4 0 1 2 3 7
3 4 5 6 12
";

#[test]
fn ply_parts_come_from_ids_and_names_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "scan.ply", PLY_ASCII);
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(s.parts.len(), 2);
    assert_eq!(s.triangles.len(), 3, "the quad is fanned into two triangles");
    // without names, the 2 x 2 m level quad at the bottom is a floor by its shape
    assert_eq!(label_of(&s, "object_id_7"), "floor");
    assert!(matches!(part(&s, "object_id_7").label_source, LabelSource::Shape { .. }));
    assert_eq!(label_of(&s, "object_id_12"), "unlabeled");
    write(dir.path(), "scan.names.json", r#"{"7": "floor", "12": "office_chair"}"#);
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&s, "floor"), "floor");
    assert_eq!(label_of(&s, "office_chair"), "chair");
    assert_eq!(s.parts[1].names, vec!["office_chair", "object_id_12"]);
}

#[test]
fn binary_ply_with_per_vertex_labels() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty ushort label\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for (p, l) in [([0f32, 0., 0.], 3u16), ([1., 0., 0.], 3), ([0., 1., 0.], 3), ([5., 0., 0.], 9)]
    {
        for c in p {
            bytes.extend(c.to_le_bytes());
        }
        bytes.extend(l.to_le_bytes());
    }
    for f in [[0u32, 1, 2], [3, 1, 2]] {
        bytes.push(3);
        for i in f {
            bytes.extend(i.to_le_bytes());
        }
    }
    let p = dir.path().join("scannet.ply");
    std::fs::write(&p, &bytes).unwrap();
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    let names: Vec<&str> = s.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["label_3", "label_9"]);
    assert_eq!(s.vertices.len(), 6, "each part holds the vertices it uses");

    // truncated data and out-of-range indices are errors naming the file
    let cut = dir.path().join("cut.ply");
    std::fs::write(&cut, &bytes[..bytes.len() - 7]).unwrap();
    let e = Scene::import(&cut, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("cut.ply"), "{e}");
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 4..].copy_from_slice(&77u32.to_le_bytes());
    let oob = dir.path().join("oob.ply");
    std::fs::write(&oob, &bad).unwrap();
    let e = Scene::import(&oob, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("oob.ply") && e.contains("77") && e.contains("out of range"), "{e}");
    let junk =
        write(dir.path(), "junk.ply", "ply\nformat ascii 1.0\nelement vertex two\nend_header\n");
    assert!(
        Scene::import(&junk, &ImportOptions::default())
            .unwrap_err()
            .to_string()
            .contains("junk.ply")
    );
}

/// The demo room's GLB damaged in 300 ways, one to three numbers of its JSON each (accessor
/// indices, component types, counts): every import gives a scene or an error naming the file,
/// never a panic.
#[test]
fn mutated_gltf_files_give_errors_not_panics() {
    let glb =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mutated.glb");
    let mut state = 7u64;
    let (mut errors, mut panics) = (0, Vec::new());
    for k in 0..300 {
        let choices: Vec<u8> =
            (0..9).map(|_| posa::seed::splitmix_next(&mut state) as u8).collect();
        let bytes = posa::fuzzing::mutate_glb(&glb, &choices).expect("the demo room is a GLB");
        std::fs::write(&path, &bytes).unwrap();
        let options = ImportOptions { max_triangles: 200_000, ..Default::default() };
        match std::panic::catch_unwind(|| Scene::import(&path, &options)) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                errors += 1;
                assert!(e.to_string().contains("mutated.glb"), "{e}");
            }
            Err(_) => panics.push(k),
        }
    }
    eprintln!("{errors} of 300 mutated files refused with an error");
    assert!(panics.is_empty(), "the import panicked on mutations {panics:?}");
    assert!(errors > 20, "only {errors} mutations were refused: the mutations do little");
}

/// The demo room's GLB with its JSON edited by `edit`.
fn demo_glb_with(edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let glb =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb")).unwrap();
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut json: serde_json::Value = serde_json::from_slice(&glb[20..20 + len]).unwrap();
    edit(&mut json);
    let mut text = serde_json::to_string(&json).unwrap();
    while !text.len().is_multiple_of(4) {
        text.push(' ');
    }
    let rest = &glb[20 + len..];
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((20 + text.len() + rest.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(rest);
    out
}

#[test]
fn a_node_graph_that_is_not_a_tree_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("graph.glb");
    let import = |bytes: Vec<u8>| {
        std::fs::write(&path, bytes).unwrap();
        Scene::import(&path, &ImportOptions::default()).map(|_| ()).unwrap_err().to_string()
    };
    // the untouched file imports (the edits below are what is refused)
    std::fs::write(&path, demo_glb_with(|_| {})).unwrap();
    assert!(Scene::import(&path, &ImportOptions::default()).is_ok());
    // the root's first child lists the root as its child: a cycle
    let e = import(demo_glb_with(|j| {
        j["nodes"][0]["children"] = serde_json::json!([1]);
        j["nodes"][1]["children"] = serde_json::json!([0]);
    }));
    assert!(e.contains("graph.glb") && e.contains("cycle"), "{e}");
    // a node that is its own child
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([0])));
    assert!(e.contains("its own child"), "{e}");
    // a node with two parents
    let e = import(demo_glb_with(|j| {
        j["nodes"][0]["children"] = serde_json::json!([2]);
        j["nodes"][1]["children"] = serde_json::json!([2]);
    }));
    assert!(e.contains("two parents"), "{e}");
    // a scene root that is also a child
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([1])));
    assert!(e.contains("node 1 is a root of scene 0 and a child of node 0"), "{e}");
    // a child past the nodes
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([99999])));
    assert!(e.contains("node 99999"), "{e}");
}

fn part<'a>(s: &'a Scene, name: &str) -> &'a posa::scene::Part {
    s.parts.iter().find(|p| p.name == name).unwrap_or_else(|| panic!("no part {name}"))
}

fn named(s: &Scene, part_name: &str) -> (String, String) {
    match &part(s, part_name).label_source {
        LabelSource::Name { name, synonym } => (name.clone(), synonym.clone()),
        other => panic!("{part_name}: {other:?}"),
    }
}

/// A 5 x 2.5 x 4 m room as real exporters name it: generic names, materials, misspellings.
fn exported_room() -> String {
    let mut o = Obj::new(|v| v);
    let (w, h, d) = (5.0, 2.5, 4.0);
    o.part("Mesh_0", Some("Material.001")).quad([
        [0.0, 0.0, 0.0],
        [0.0, 0.0, d],
        [w, 0.0, d],
        [w, 0.0, 0.0],
    ]);
    o.part("Object001", Some("Material.001")).quad([
        [0.0, 0.0, 0.0],
        [0.0, h, 0.0],
        [0.0, h, d],
        [0.0, 0.0, d],
    ]);
    o.part("Cube.003", Some("Wall_Paint")).quad([
        [w, 0.0, 0.0],
        [w, 0.0, d],
        [w, h, d],
        [w, h, 0.0],
    ]);
    o.part("couch_cusion", Some("fabric_blue")).cuboid([2.0, 0.45, 3.2], [2.5, 0.6, 3.7]);
    o.part("sofa_cushion", Some("fabric_blue")).cuboid([2.6, 0.45, 3.2], [3.1, 0.6, 3.7]);
    o.part("chiar", Some("Oak_Wood")).cuboid([1.0, 0.0, 1.0], [1.45, 0.9, 1.45]);
    o.part("matress", None).cuboid([0.5, 0.3, 2.0], [2.0, 0.5, 3.9]);
    o.part("pilow", None).cuboid([0.6, 0.5, 3.5], [1.0, 0.6, 3.8]);
    o.part("sofaa", Some("fabric_blue")).cuboid([2.0, 0.0, 3.1], [4.0, 0.45, 3.9]);
    o.part("Chair", Some("Sofa_Fabric")).cuboid([3.0, 0.0, 1.0], [3.45, 0.9, 1.45]);
    o.part("Mesh_12", Some("Sofa_Fabric")).cuboid([3.5, 0.0, 1.0], [3.9, 0.4, 1.4]);
    o.part("Plane.001", Some("Light_Oak")).cuboid([1.5, 0.0, 0.2], [1.9, 0.4, 0.6]);
    o.part("Cylinder.002", Some("chrome")).cuboid([2.2, 0.0, 0.2], [2.4, 1.0, 0.4]);
    // a wardrobe against the wall, as tall as the room nearly: no wall, its sides reach in
    o.part("Object002", Some("Oak_Wood")).cuboid([4.4, 0.0, 0.2], [5.0, 2.3, 1.4]);
    o.part("Armchair", None);
    o.line("g seat");
    o.cuboid([1.0, 0.0, 2.5], [1.6, 0.4, 3.0]);
    o.text
}

#[test]
fn generic_names_materials_and_misspellings_label_by_the_order_of_evidence() {
    let dir = tempfile::tempdir().unwrap();
    // no MTL file: the material names still count
    let p = write(dir.path(), "exported.obj", &exported_room());
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!((s.frame.up, s.frame.scale), (UpAxis::Y, 1.0));
    let class = |n: &str| label_of(&s, n);
    // misspellings one edit from a synonym, the head noun last
    assert_eq!(class("couch_cusion"), "cushion");
    assert_eq!(named(&s, "couch_cusion"), ("couch_cusion".into(), "cushion".into()));
    assert_eq!(class("sofa_cushion"), "cushion");
    assert_eq!((class("chiar"), class("matress"), class("pilow")), ("chair", "bed", "cushion"));
    assert_eq!(class("sofaa"), "sofa");
    assert!(
        warned(&s, &["near spelling", "couch_cusion (`cusion` read as cushion)", "chiar"]),
        "{:?}",
        s.warnings
    );
    // own names over material names; material names where the own names are generic
    assert_eq!(class("Chair"), "chair");
    assert_eq!(named(&s, "Chair").0, "Chair");
    assert_eq!(class("Mesh_12"), "sofa");
    assert_eq!(named(&s, "Mesh_12"), ("Sofa_Fabric".into(), "sofa".into()));
    assert_eq!(class("Cube.003"), "wall");
    assert_eq!(named(&s, "Cube.003").0, "Wall_Paint");
    assert_eq!(part(&s, "Cube.003").names, ["Cube.003", "Wall_Paint"]);
    // generic words name nothing, not even as near spellings (plane is one edit from plant),
    // and `light` names nothing in a material
    for generic in ["Plane.001", "Cylinder.002", "Object002"] {
        assert_eq!(class(generic), "unlabeled", "{generic}");
        assert_eq!(part(&s, generic).label_source, LabelSource::Unlabeled);
    }
    // a group inside an object is named by both
    // (the material of the object before, `usemtl` lasting until the next)
    assert_eq!(part(&s, "seat").names, ["seat", "Armchair", "Oak_Wood"]);
    assert_eq!(class("seat"), "chair");
    // where no name says anything, the shape: a floor and a wall
    assert_eq!(class("Mesh_0"), "floor");
    assert_eq!(
        part(&s, "Mesh_0").label_source,
        LabelSource::Shape { rule: posa::scene::shape_labels::FLOOR_RULE.into() }
    );
    assert_eq!(class("Object001"), "wall");
    assert_eq!(
        part(&s, "Object001").label_source,
        LabelSource::Shape { rule: posa::scene::shape_labels::WALL_RULE.into() }
    );
    assert!(
        warned(&s, &["labelled by their shape", "Mesh_0 (floor)", "Object001 (wall)"]),
        "{:?}",
        s.warnings
    );
    assert!(
        warned(&s, &["unlabeled", "Plane.001", "Cylinder.002", "Object002"]),
        "{:?}",
        s.warnings
    );

    // a class set by hand is kept through an export, whatever the shape says; the rest is
    // labelled again alike
    let mut s = s;
    let floor = s.parts.iter().position(|p| p.name == "Mesh_0").unwrap();
    s.set_part_label(floor, class_id("table").unwrap()).unwrap();
    let out = dir.path().join("back.glb");
    let populated = posa::export::Populated {
        scene: Some(&s),
        bodies: &[],
        body_textures: &[],
        body_skins: &[],
    };
    posa::export::write_populated(&out, &populated).unwrap();
    let back = Scene::import(&out, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&back, "Mesh_0"), "table");
    assert_eq!(part(&back, "Mesh_0").label_source, LabelSource::Override);
    for p in &s.parts {
        if p.name != "Mesh_0" {
            assert_eq!(label_of(&back, &p.name), CLASSES[p.label as usize], "{}", p.name);
        }
    }
}

#[test]
fn gltf_material_and_group_names_are_weaker_evidence_than_the_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let tri: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    std::fs::write(dir.path().join("tri.bin"), bytemuck::cast_slice(&tri)).unwrap();
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,2,3,4]}],
        "nodes":[{"name":"Bed_0","children":[1]},{"name":"Object_4","mesh":0},
                 {"name":"Chair","mesh":1},{"name":"Mesh_3","mesh":1},
                 {"name":"Room","children":[5]},{"name":"Object_7","mesh":0}],
        "meshes":[{"name":"Mesh.001","primitives":[{"attributes":{"POSITION":0}}]},
                  {"name":"Cube.003","primitives":[{"attributes":{"POSITION":0},"material":0}]}],
        "materials":[{"name":"Sofa_Fabric"}],
        "buffers":[{"uri":"tri.bin","byteLength":36}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}]}"#;
    let p = write(dir.path(), "sketchfab.gltf", json);
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&s, "Object_4"), "bed");
    assert_eq!(named(&s, "Object_4"), ("Bed_0".into(), "bed".into()));
    assert_eq!(label_of(&s, "Chair"), "chair");
    assert_eq!(label_of(&s, "Mesh_3"), "sofa");
    assert_eq!(named(&s, "Mesh_3").0, "Sofa_Fabric");
    // `room` holds everything: as a group it names nothing
    assert_eq!(label_of(&s, "Object_7"), "unlabeled");
}
