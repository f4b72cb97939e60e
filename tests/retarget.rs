//! A model run on a body of another topology through a vertex correspondence: the default body
//! with its vertices in another order (and scaled) is a body of another topology whose true
//! correspondence is known, so every step can be checked against it.

use glam::Vec3;
use posa::body::{Body, BodyError, BodyParams, DefaultBody, PosedBody};
use posa::place::*;
use posa::pose::PoseLibrary;

mod common;
use common::room::{body, model, room};

/// The default body with its vertices reversed and everything scaled by `scale` about the
/// origin: another topology, the same surface.
struct Reordered {
    inner: &'static DefaultBody,
    scale: f32,
    template: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
}

impl Reordered {
    fn new(scale: f32) -> Self {
        let inner = body();
        let n = inner.vertex_count() as u32;
        let template = inner.template().iter().rev().map(|v| *v * scale).collect();
        // vertex i of the inner body is vertex n - 1 - i here
        let faces = inner.faces().iter().map(|f| f.map(|i| n - 1 - i)).collect();
        Self { inner, scale, template, faces }
    }

    /// This body's vertex of the inner body's vertex `i`.
    fn of(&self, i: u32) -> u32 {
        self.inner.vertex_count() as u32 - 1 - i
    }
}

impl Body for Reordered {
    fn name(&self) -> &str {
        "reordered"
    }
    fn template(&self) -> &[Vec3] {
        &self.template
    }
    fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
    fn joint_names(&self) -> &[String] {
        self.inner.joint_names()
    }
    fn joint_parents(&self) -> &[i32] {
        self.inner.joint_parents()
    }
    fn shape_count(&self) -> usize {
        self.inner.shape_count()
    }
    fn pose_into(&self, params: &BodyParams, out: &mut PosedBody) -> Result<(), BodyError> {
        let mut params = params.clone();
        if self.scale != 0.0 {
            params.transl /= self.scale;
        }
        let p = self.inner.pose(&params)?;
        out.vertices = p.vertices.iter().rev().map(|v| *v * self.scale).collect();
        out.joints = p.joints.iter().map(|v| *v * self.scale).collect();
        out.body_joints = p.body_joints.iter().map(|v| *v * self.scale).collect();
        out.transforms = p.transforms;
        Ok(())
    }
}

fn params(pose: &str) -> BodyParams {
    PoseLibrary::bundled().unwrap().get(pose).unwrap().to_params()
}

#[test]
fn the_correspondence_of_a_reordered_body_is_its_order() {
    for scale in [1.0, 1.1] {
        let target = Reordered::new(scale);
        let m = model().retargeted(body(), &target).unwrap();
        let c = m.correspondence().expect("another topology");
        assert_eq!(c.target_vertices(), body().vertex_count());
        assert_eq!(m.body_vertex_count(), body().vertex_count());
        let want: Vec<u32> = model().level_vertices().iter().map(|&i| target.of(i)).collect();
        assert_eq!(m.level_vertices(), want.as_slice(), "scale {scale}");
        assert!(c.max_gap < 1e-4, "scale {scale}: gaps up to {} m", c.max_gap);
        // a field of the model's body carried over is the same field in the other order (a
        // linear one, so that the barycentric interpolation is exact anywhere)
        let field: Vec<f32> =
            body().template().iter().map(|v| v.x + 2.0 * v.y - 3.0 * v.z).collect();
        let carried = c.carry_f32(&field);
        let labels: Vec<u8> = (0..body().vertex_count()).map(|i| (i % 42) as u8).collect();
        let carried_labels = c.carry_labels(&labels);
        for i in 0..body().vertex_count() as u32 {
            let j = target.of(i) as usize;
            let d = (carried[j] - field[i as usize]).abs();
            assert!(d < 1e-4, "vertex {i}: {} vs {}", carried[j], field[i as usize]);
            assert_eq!(carried_labels[j], labels[i as usize], "vertex {i}");
        }
    }
    // the model's own body needs no correspondence
    let same = model().retargeted(body(), body()).unwrap();
    assert!(same.correspondence().is_none());
    assert_eq!(same.level_vertices(), model().level_vertices());
}

#[test]
fn a_reordered_body_samples_the_maps_of_the_original() {
    let target = Reordered::new(1.0);
    let m = model().retargeted(body(), &target).unwrap();
    for pose in ["sit_upright", "lie_back"] {
        let p = params(pose);
        let a = model().sample(&body().pose(&p).unwrap(), &p, 3, 5).unwrap();
        let b = m.sample(&target.pose(&p).unwrap(), &p, 3, 5).unwrap();
        assert_eq!(a, b, "{pose}: the same vertices in the same order give the same maps");
        let (ca, la) = model().on_full_body(&a[0]);
        let (cb, lb) = m.on_full_body(&b[0]);
        for i in 0..ca.len() as u32 {
            let j = target.of(i) as usize;
            assert!((ca[i as usize] - cb[j]).abs() < 1e-4, "{pose}: vertex {i}");
            assert_eq!(la[i as usize], lb[j], "{pose}: vertex {i}");
        }
    }
    // the original body is now the wrong body for this model
    let p = params("sit_upright");
    let mut short = target.pose(&p).unwrap();
    short.vertices.pop();
    assert!(m.sample(&short, &p, 1, 0).is_err());
}

#[test]
fn a_body_of_another_topology_is_placed_as_the_original() {
    let r = room();
    let world = World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf };
    let target = Reordered::new(1.0);
    let m = model().retargeted(body(), &target).unwrap();
    let request = Request { name: "sit_upright".into(), params: params("sit_upright") };
    let s = PopulateSettings::default();
    let place = |b: &dyn Body, m: &posa::model::PosaModel| match place_one(
        &Placer { world, body: b, model: m, settings: &s },
        &request,
        &[],
        3,
        &|_| true,
    )
    .unwrap()
    {
        Outcome::Placed(p) => p,
        Outcome::Unplaced { reason, .. } => panic!("not placed: {reason}"),
    };
    let a = place(body(), model());
    let b = place(&target, &m);
    let moved = (a.params.transl - b.params.transl).length();
    assert!(moved < 1e-3, "the placements differ by {moved} m");
    assert_eq!(b.vertices.len(), target.vertex_count());
    assert_eq!(b.contact_probability.len(), target.vertex_count());
    assert!(b.check.contact == 1.0 && b.check.non_collision >= 0.9, "{:?}", b.check);
}

#[test]
fn a_body_that_cannot_be_paired_is_refused() {
    let target = Reordered::new(1.0);
    // the source must be the body the hierarchy was made for
    let err = model().retargeted(&target, &target).unwrap_err().to_string();
    assert!(err.contains("reordered"), "{err}");
    // a body squashed to a point has no T-pose to pair
    let err = model().retargeted(body(), &Reordered::new(0.0)).unwrap_err().to_string();
    assert!(err.contains("reordered") && err.contains("flat"), "{err}");
}
