//! The synthetic interaction dataset: posed bodies with scenes built around them, and the
//! dataset format the trainer reads.
//!
//! POSA was trained on PROX (licensed); this generator stands in for it (REFERENCE.md §3). For
//! each sample, drawn from `(seed, index)` alone so that any thread count gives the same bytes:
//! 1. a pose family (weights in [`SynthSettings::family_weights`]), a variant of it (a library
//!    pose or its mirror image, [`variants`]) and a layout template ([`LAYOUTS`]);
//! 2. joint angles varied within anatomical limits and shape coefficients from `N(0, 1)`;
//! 3. a scene built around the posed body so that its supports are real (floor under the feet,
//!    seat top at the lowest buttock/thigh vertex, backrest tangent to the back, mattress under
//!    a lying body, table top under a reaching hand, wall at a leaning back), jittered by up to
//!    2 cm, in a room with distractor furniture at least 0.3 m from the body (`build`);
//! 4. the feature map of the selected vertices with [`crate::features::exact`], the code
//!    inference uses: exact distances and classes of the nearest triangle from the BVH, the sign
//!    from a field over the body's box evaluated exactly from the closed boxes the scene is made
//!    of (negative inside a box, the floor is ground), which is what [`crate::sdf::Sdf::build`]'s
//!    connectivity rule gives for closed boxes, without a room-sized grid per sample;
//! 5. a check that the contacts make sense (a sitting body touches its seat class with its
//!    buttocks or thighs and the floor with its feet, a lying body its mattress, ...; no vertex
//!    more than 3 cm inside anything, no head contact when standing), else the sample is redrawn
//!    and the reason counted.
//!
//! The vertices are stored in the canonical frame ([`crate::body::canonical_frame`]). The
//! split is by pose variant and layout template ([`HELD_OUT_VARIANTS`], [`LayoutSpec::held_out`]);
//! see [`format`](mod@format) for the files and [`Dataset`] for the reader. Real data (body
//! parameters per frame and a labelled scene) goes through [`import_frames`] into the same format.

mod build;
pub mod format;
mod frames;
mod real;
mod regions;
mod rng;
pub(crate) use rng::Rng;
mod selection;
mod stats;
mod variants;

pub use build::{LAYOUTS, LayoutSpec};
pub use format::{Dataset, LayoutInfo, Manifest, ShardInfo, VariantInfo};
pub use frames::{Frame, Imported, frames_from_z_up, import_frames, read_frames};
pub use real::{Furniture, Piece, Use as PieceUse};
pub use regions::{BodyRegions, Region, body_regions};
pub use selection::VertexSelection;
pub(crate) use selection::selection_hash;
pub use stats::{FamilyStats, SynthStats};
pub use variants::{FAMILIES, HELD_OUT_VARIANTS, Variant, variants};

use crate::atomic::WriteError;
use crate::body::{Body, BodyError, BodyParams, PosedBody, canonical_frame, yaw_of};
use crate::bvh::TriangleBvh;
use crate::features::{FeatureMap, exact};
use crate::npz::NpzError;
use crate::pose::{PoseError, PoseLibrary};
use crate::scene::Scene;
use build::{BodyView, Built, Reject};
use glam::{Quat, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// An error generating, writing or reading a dataset; file errors name the file (and the field).
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The body cannot be posed.
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The pose library is unusable.
    #[error(transparent)]
    Pose(#[from] PoseError),
    /// A shard cannot be read, or one of its arrays is unusable (wrong shape, NaN, ...).
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// A file cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The settings or inputs cannot make a dataset.
    #[error("synth settings: {0}")]
    Settings(String),
    /// A file or folder cannot be read or created.
    #[error("{path}: {problem}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// The manifest is missing, malformed or inconsistent.
    #[error("{path}: {problem}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong, naming the field.
        problem: String,
    },
    /// A shard array holds values the format does not allow.
    #[error("{path}: array `{field}`: {problem}")]
    Field {
        /// The shard.
        path: PathBuf,
        /// The array.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// A line of a frames file is unusable.
    #[error("{path}:{line}: {problem}")]
    Frames {
        /// The frames file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// No attempt gave a valid sample.
    #[error("sample {index}: no valid sample in {attempts} attempts (last: {reason})")]
    Exhausted {
        /// The sample.
        index: u64,
        /// Attempts made.
        attempts: u32,
        /// Why the last one was refused.
        reason: String,
    },
    /// Cancelled through the progress callback.
    #[error("the dataset generation was cancelled")]
    Cancelled,
}

/// How to generate a dataset. Stored in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthSettings {
    /// Samples to generate.
    pub samples: usize,
    /// The seed; sample `i` depends on `(seed, i)` only.
    pub seed: u64,
    /// Samples per shard file.
    pub shard_size: usize,
    /// The share of samples drawn from held-out variant/layout combinations.
    pub held_out_fraction: f32,
    /// Relative weight of each family in [`FAMILIES`].
    pub family_weights: BTreeMap<String, f32>,
    /// The least and most distractor pieces per room.
    pub distractors: [u32; 2],
    /// Grid spacing of the sign field around the body (metres).
    pub sign_voxel: f32,
    /// Attempts per sample before giving up.
    pub max_attempts: u32,
    /// The share of the samples of a pose that real furniture suits (sitting, lying) put on a
    /// real piece rather than a built one, when the generator has a furniture folder
    /// ([`Generator::with_furniture`]).
    #[serde(default)]
    pub real_share: f32,
    /// Real pieces whose id starts with one of these are held out (the `*_unseen` layouts).
    #[serde(default = "default_real_held_out")]
    pub real_held_out: Vec<String>,
}

fn default_real_held_out() -> Vec<String> {
    vec!["kenney_".to_string()]
}

impl Default for SynthSettings {
    fn default() -> Self {
        let family_weights = [
            ("standing", 0.18),
            ("walking", 0.06),
            ("reaching", 0.10),
            ("leaning", 0.08),
            ("sitting", 0.32),
            ("sitting_floor", 0.06),
            ("kneeling", 0.05),
            ("lying", 0.15),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        Self {
            samples: 1000,
            seed: 0,
            shard_size: 1024,
            held_out_fraction: 0.1,
            family_weights,
            distractors: [2, 5],
            sign_voxel: 0.025,
            max_attempts: 24,
            real_share: 0.0,
            real_held_out: default_real_held_out(),
        }
    }
}

impl SynthSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::Settings(m));
        if self.samples == 0 {
            return bad("samples must be at least 1".into());
        }
        if self.shard_size == 0 {
            return bad("shard_size must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.held_out_fraction) {
            return bad(format!("held_out_fraction {} is not in 0..=1", self.held_out_fraction));
        }
        for (k, w) in &self.family_weights {
            if !FAMILIES.contains(&k.as_str()) {
                return bad(format!("family_weights names `{k}`; families are {FAMILIES:?}"));
            }
            if !(w.is_finite() && *w >= 0.0) {
                return bad(format!("family_weights.{k} = {w} is not a weight"));
            }
        }
        if self.family_weights.values().sum::<f32>() <= 0.0 {
            return bad("every family weight is zero".into());
        }
        if self.distractors[0] > self.distractors[1] || self.distractors[1] > 16 {
            return bad(format!("distractors {:?}: min <= max <= 16", self.distractors));
        }
        if !(0.005..=0.1).contains(&self.sign_voxel) {
            return bad(format!("sign_voxel {} m is not in 0.005..=0.1", self.sign_voxel));
        }
        if !(0.0..=1.0).contains(&self.real_share) {
            return bad(format!("real_share {} is not in 0..=1", self.real_share));
        }
        if self.max_attempts == 0 {
            return bad("max_attempts must be at least 1".into());
        }
        Ok(())
    }
}

/// One sample as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Its index in the dataset (its random stream for synthetic data).
    pub index: u64,
    /// Family id (index into the manifest's families).
    pub family: u8,
    /// Variant id (index into the manifest's variants).
    pub variant: u16,
    /// Layout id (index into the manifest's layouts).
    pub layout: u8,
    /// 0 = train, 1 = held out.
    pub split: u8,
    /// The body parameters in the sample's scene frame (floor at y = 0).
    pub params: BodyParams,
    /// The selected vertices in the canonical frame.
    pub vertices: Vec<Vec3>,
    /// The feature map of the selected vertices.
    pub features: FeatureMap,
}

/// A generated sample with its scene and full posed body (scene frame), for pictures and checks.
pub struct Generated {
    /// The sample as stored.
    pub sample: Sample,
    /// The scene built around the body.
    pub scene: Scene,
    /// The full posed body in the scene frame.
    pub posed: PosedBody,
    /// Why earlier attempts were refused.
    pub rejected: Vec<&'static str>,
}

/// The generator: a body, the stored vertices, the settings and the variant and layout tables.
pub struct Generator<'a> {
    body: &'a dyn Body,
    selection: VertexSelection,
    settings: SynthSettings,
    regions: BodyRegions,
    selected_regions: Vec<Region>,
    variants: Vec<Variant>,
    family_weights: Vec<f32>,
    /// Per family: `[train, held out]`, each a list of (variant, compatible layouts).
    combos: Vec<[Combos; 2]>,
    /// Real seats and beds, if the generator has a furniture folder.
    furniture: Option<Furniture>,
}

/// Pose variants with their compatible layouts.
type Combos = Vec<(u16, Vec<u8>)>;

/// What a sample is drawn as.
#[derive(Debug, Clone, Copy)]
struct Plan {
    family: usize,
    variant: u16,
    layout: u8,
    split: u8,
}

/// Whether a variant needs a backrest (a reclined sitting pose).
fn needs_backrest(v: &Variant) -> bool {
    v.family == "sitting" && v.global_orient.x < -0.3
}

impl<'a> Generator<'a> {
    /// A generator for `body` storing `selection`, over the bundled pose library.
    pub fn new(
        body: &'a dyn Body,
        selection: VertexSelection,
        settings: SynthSettings,
    ) -> Result<Self, SynthError> {
        settings.validate()?;
        selection.validate(body.vertex_count())?;
        let regions = body_regions(body)?;
        let selected_regions =
            selection.indices.iter().map(|&i| regions.region[i as usize]).collect();
        let variants = variants(&PoseLibrary::designed()?);
        let (combos, family_weights) = combos(&variants, &settings, None)?;
        Ok(Self {
            body,
            selection,
            settings,
            regions,
            selected_regions,
            variants,
            family_weights,
            combos,
            furniture: None,
        })
    }

    /// The generator with real furniture: [`SynthSettings::real_share`] of the sitting and
    /// lying samples are put on its seats and beds (the `sit_real` and `lie_real` layouts; the
    /// held-out pieces make the `*_unseen` ones).
    pub fn with_furniture(mut self, furniture: Furniture) -> Result<Self, SynthError> {
        let (combos, family_weights) = combos(&self.variants, &self.settings, Some(&furniture))?;
        self.combos = combos;
        self.family_weights = family_weights;
        self.furniture = Some(furniture);
        Ok(self)
    }

    /// The pose variants, in id order.
    pub fn variants(&self) -> &[Variant] {
        &self.variants
    }

    /// The body's regions (all vertices).
    pub fn regions(&self) -> &BodyRegions {
        &self.regions
    }

    /// The regions of the stored vertices.
    pub fn selected_regions(&self) -> &[Region] {
        &self.selected_regions
    }

    /// The settings.
    pub fn settings(&self) -> &SynthSettings {
        &self.settings
    }

    /// The stored vertices.
    pub fn selection(&self) -> &VertexSelection {
        &self.selection
    }

    fn plan(&self, rng: &mut Rng) -> Plan {
        let family = rng.weighted(&self.family_weights);
        let [train, held] = &self.combos[family];
        let want_held = rng.chance(self.settings.held_out_fraction);
        let split = if (want_held && !held.is_empty()) || train.is_empty() { 1 } else { 0 };
        let list = if split == 1 { held } else { train };
        let (variant, layouts) = &list[rng.index(list.len())];
        let (real, built): (Vec<u8>, Vec<u8>) =
            layouts.iter().partition(|l| build::is_real(&LAYOUTS[**l as usize]));
        let layout = if real.is_empty() || built.is_empty() {
            layouts[rng.index(layouts.len())]
        } else if rng.chance(self.settings.real_share) {
            real[rng.index(real.len())]
        } else {
            built[rng.index(built.len())]
        };
        Plan { family, variant: *variant, layout, split }
    }

    /// Generates sample `index` (redrawing refused attempts), with its scene.
    pub fn sample(&self, index: u64) -> Result<Generated, SynthError> {
        let max = self.settings.max_attempts;
        let mut rejected = Vec::new();
        let mut plan = self.plan(&mut Rng::new(self.settings.seed, index, 0));
        for attempt in 0..max {
            // keep the drawn family/variant/layout for the first half of the attempts
            if attempt > 0 && attempt >= max / 2 {
                plan = self.plan(&mut Rng::new(self.settings.seed, index, attempt as u64 + 1000));
            }
            let mut rng = Rng::new(self.settings.seed, index, attempt as u64 + 1);
            match self.attempt(index, plan, &mut rng)? {
                Ok((sample, scene, posed)) => {
                    return Ok(Generated { sample, scene, posed, rejected });
                }
                Err(reason) => rejected.push(reason),
            }
        }
        Err(SynthError::Exhausted {
            index,
            attempts: max,
            reason: rejected.last().copied().unwrap_or("none").to_string(),
        })
    }

    fn attempt(
        &self,
        index: u64,
        plan: Plan,
        rng: &mut Rng,
    ) -> Result<Result<(Sample, Scene, PosedBody), Reject>, SynthError> {
        let variant = &self.variants[plan.variant as usize];
        let spec = &LAYOUTS[plan.layout as usize];
        let family = FAMILIES[plan.family];
        let mut params = variant.draw(rng, self.body.shape_count().min(format::BETAS));
        // upright bodies face +Z; lying bodies are turned so that the head points to -Z
        let turn = |params: &mut BodyParams, yaw: f32| {
            params.global_orient = axis_angle(
                Quat::from_rotation_y(yaw) * Quat::from_scaled_axis(params.global_orient),
            );
        };
        let yaw = yaw_of(params.global_orient);
        turn(&mut params, -yaw);
        let mut posed = self.body.pose(&params)?;
        if family == "lying" {
            let h = posed.body_joints[15] - posed.body_joints[0];
            turn(&mut params, std::f32::consts::PI - h.x.atan2(h.z));
            posed = self.body.pose(&params)?;
        }
        // bodies resting on the floor or a mattress settle onto the part they rest on
        let rests_on: &[Region] = match family {
            "sitting_floor" => &[Region::Buttocks, Region::Thigh],
            "kneeling" => &[Region::Shin],
            "lying" => &Region::TRUNK,
            _ => &[],
        };
        if !rests_on.is_empty() {
            let tilt = settle(&posed, &self.regions, rests_on);
            params.global_orient = axis_angle(tilt * Quat::from_scaled_axis(params.global_orient));
            posed = self.body.pose(&params)?;
        }
        let mut piece: Option<&Piece> = None;
        let mut built: Built = if build::is_real(spec) {
            let furniture = self.furniture.as_ref().ok_or_else(|| {
                SynthError::Settings(format!("layout `{}` needs a furniture folder", spec.name))
            })?;
            let usage = if family == "lying" { PieceUse::Bed } else { PieceUse::Seat };
            let pool = furniture.pool(usage, spec.held_out, needs_backrest(variant));
            if pool.is_empty() {
                return Ok(Err("no real piece suits the pose"));
            }
            let p = &furniture.pieces[pool[rng.index(pool.len())]];
            let request = real::Request {
                body: self.body,
                regions: &self.regions,
                family,
                needs_backrest: needs_backrest(variant),
            };
            let rested = match real::rest_on(&request, &mut params, &mut posed, p, rng)? {
                Ok(r) => r,
                Err(r) => return Ok(Err(r)),
            };
            piece = Some(p);
            Built {
                solids: Vec::new(),
                floor_y: 0.0,
                expect: rested.expect,
                wall: rested.wall,
                rest_class: build::CLASS.floor,
                keep_clear: vec![(p.lo, p.hi)],
            }
        } else {
            let view = BodyView::new(&posed.vertices, &self.regions, &posed.body_joints);
            match build::build(spec.kind, family, &view, rng, needs_backrest(variant)) {
                Ok(b) => b,
                Err(r) => return Ok(Err(r)),
            }
        };
        let view = BodyView::new(&posed.vertices, &self.regions, &posed.body_joints);
        let [lo, hi] = self.settings.distractors;
        let count = lo as usize + rng.index((hi - lo + 1) as usize);
        build::furnish(&mut built, &view, rng, count);
        if built.solids.iter().any(|s| view.penetrates(s)) {
            return Ok(Err("penetration"));
        }
        // the scene frame: floor at y = 0, the pelvis above the origin
        let pelvis = posed.body_joints[0];
        let shift = Vec3::new(-pelvis.x, -built.floor_y, -pelvis.z);
        for s in &mut built.solids {
            s.center += shift;
        }
        real::translate(&mut posed, &mut params, shift);

        let mut scene = build::scene_of(&built.solids);
        if let Some(p) = piece {
            p.append_to(&mut scene, shift);
        }
        let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
        let selected: Vec<Vec3> =
            self.selection.indices.iter().map(|&i| posed.vertices[i as usize]).collect();
        let piece_field = piece.map(|p| {
            move |x: Vec3| {
                let local = x - shift;
                (p.sdf.value(local), p.sdf.label(local))
            }
        });
        let extra = piece_field.as_ref().map(|f| f as &dyn Fn(Vec3) -> (f32, u8));
        let sdf = build::sign_field(&built.solids, &selected, self.settings.sign_voxel, extra);
        let features = exact(&selected, &scene, &bvh, &sdf);
        if let Err(r) = check(&built, family, &features, &self.selected_regions) {
            return Ok(Err(r));
        }
        let frame = canonical_frame(params.global_orient, posed.body_joints[0]);
        let vertices = selected.iter().map(|v| frame.transform_point3(*v)).collect();
        let sample = Sample {
            index,
            family: plan.family as u8,
            variant: plan.variant,
            layout: plan.layout,
            split: plan.split,
            params,
            vertices,
            features,
        };
        Ok(Ok((sample, scene, posed)))
    }

    /// The manifest's variant, layout and family tables for this generator.
    fn tables(&self) -> (Vec<String>, Vec<VariantInfo>, Vec<LayoutInfo>) {
        let families = FAMILIES.iter().map(|f| f.to_string()).collect();
        let variants = self
            .variants
            .iter()
            .map(|v| VariantInfo {
                name: v.name.clone(),
                family: v.family.clone(),
                pose: v.pose.clone(),
                mirrored: v.mirrored,
                held_out: v.held_out,
            })
            .collect();
        let layouts = LAYOUTS
            .iter()
            .map(|l| LayoutInfo {
                name: l.name.to_string(),
                family: l.family.to_string(),
                held_out: l.held_out,
                description: l.description.to_string(),
            })
            .collect();
        (families, variants, layouts)
    }

    /// Generates the whole dataset into `out` (shards, then the manifest), in parallel on rayon's
    /// pool. `progress` gets the fraction done and returns `false` to cancel.
    pub fn write(
        &self,
        out: &Path,
        progress: &(dyn Fn(f32) -> bool + Sync),
    ) -> Result<SynthStats, SynthError> {
        let n = self.settings.samples;
        let mut writer = format::DatasetWriter::create(out, self.selection.indices.len())?;
        let mut stats = SynthStats::default();
        let done = AtomicUsize::new(0);
        let cancelled = AtomicBool::new(false);
        let mut start = 0;
        while start < n {
            let end = (start + self.settings.shard_size).min(n);
            let results: Vec<Result<(Sample, Vec<&'static str>), SynthError>> = (start..end)
                .into_par_iter()
                .map(|i| {
                    if cancelled.load(Ordering::Relaxed) {
                        return Err(SynthError::Cancelled);
                    }
                    let g = self.sample(i as u64)?;
                    let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if !progress(k as f32 / n as f32) {
                        cancelled.store(true, Ordering::Relaxed);
                    }
                    Ok((g.sample, g.rejected))
                })
                .collect();
            let mut samples = Vec::with_capacity(end - start);
            for r in results {
                let (s, rejected) = r?;
                stats.add(FAMILIES[s.family as usize], &s, &rejected);
                samples.push(s);
            }
            if cancelled.load(Ordering::Relaxed) {
                return Err(SynthError::Cancelled);
            }
            writer.shard(&samples)?;
            start = end;
        }
        let (families, variants, layouts) = self.tables();
        writer.finish(format::Header {
            body: self.body.name().to_string(),
            selection: self.selection.clone(),
            families,
            variants,
            layouts,
            split_rule: SPLIT_RULE.to_string(),
            generator: serde_json::json!({
                "source": "synthetic",
                "settings": self.settings,
                "furniture": self.furniture.as_ref().map(|f| {
                    f.pieces.iter().map(|p| (p.id.clone(), p.held_out)).collect::<Vec<_>>()
                }),
            }),
            stats: serde_json::to_value(&stats).unwrap_or_default(),
        })?;
        Ok(stats)
    }
}

/// Per family, the (variant, layouts) combinations of each split, and the family weights (0
/// for a family with no combination). Real layouts count where `furniture` has pieces for them
/// and the settings give them a share.
fn combos(
    variants: &[Variant],
    settings: &SynthSettings,
    furniture: Option<&Furniture>,
) -> Result<(Vec<[Combos; 2]>, Vec<f32>), SynthError> {
    let mut combos = Vec::new();
    let mut family_weights = Vec::new();
    let real_ok = |l: &LayoutSpec, backrest: bool| {
        let Some(f) = furniture.filter(|_| settings.real_share > 0.0) else { return false };
        let usage = if l.family == "lying" { PieceUse::Bed } else { PieceUse::Seat };
        !f.pool(usage, l.held_out, backrest).is_empty()
    };
    for family in FAMILIES {
        let mut split: [Combos; 2] = [Vec::new(), Vec::new()];
        for (vi, v) in variants.iter().enumerate().filter(|(_, v)| v.family == family) {
            let mut by_split: [Vec<u8>; 2] = [Vec::new(), Vec::new()];
            for (li, l) in LAYOUTS.iter().enumerate() {
                if l.family != family || (needs_backrest(v) && !l.backrest) {
                    continue;
                }
                if build::is_real(l) && !real_ok(l, needs_backrest(v)) {
                    continue;
                }
                by_split[(v.held_out || l.held_out) as usize].push(li as u8);
            }
            for (s, layouts) in by_split.into_iter().enumerate() {
                if !layouts.is_empty() {
                    split[s].push((vi as u16, layouts));
                }
            }
        }
        let any = !split[0].is_empty() || !split[1].is_empty();
        let w = settings.family_weights.get(family).copied().unwrap_or(0.0);
        family_weights.push(if any { w } else { 0.0 });
        combos.push(split);
    }
    if family_weights.iter().sum::<f32>() <= 0.0 {
        return Err(SynthError::Settings("no family with a weight has poses".into()));
    }
    Ok((combos, family_weights))
}

/// The split rule recorded in synthetic manifests.
pub const SPLIT_RULE: &str = "split = 1 (held out) iff the sample's variant has held_out = true \
    or its layout has held_out = true (whole pose variants and whole layout templates are held \
    out, never single frames); a sample is drawn from a held-out combination with probability \
    settings.held_out_fraction, otherwise from a training one; every family keeps training variants.";

/// Generates a dataset into `out`: [`Generator::new`] then [`Generator::write`].
pub fn generate(
    body: &dyn Body,
    selection: VertexSelection,
    settings: SynthSettings,
    out: &Path,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<SynthStats, SynthError> {
    Generator::new(body, selection, settings)?.write(out, progress)
}

/// A rotation as an axis-angle vector of angle at most pi.
pub(crate) fn axis_angle(q: Quat) -> Vec3 {
    if q.w < 0.0 { (-q).to_scaled_axis() } else { q.to_scaled_axis() }
}

/// The tilt (about X and Z through the pelvis, up to 12 degrees) that brings the `support`
/// regions of a body down to its lowest point: a kneeling body rests on its shins, a lying one on
/// its trunk, whatever the varied joints did to its hands and feet. Tilts are paid for by half
/// the height they move the body's ends by, so a long lying body tilts less than a kneeling one.
fn settle(posed: &PosedBody, regions: &BodyRegions, support: &[Region]) -> Quat {
    let p = posed.body_joints[0];
    let mask: Vec<bool> = regions.region.iter().map(|r| support.contains(r)).collect();
    let reach = posed.vertices.iter().fold(Vec3::ZERO, |m, v| m.max((*v - p).abs()));
    let step = 3f32.to_radians();
    let mut best = (f32::INFINITY, Quat::IDENTITY);
    for ix in -4i32..=4 {
        for iz in -4i32..=4 {
            let (ax, az) = (ix as f32 * step, iz as f32 * step);
            let r = Quat::from_rotation_x(ax) * Quat::from_rotation_z(az);
            let up = glam::Mat3::from_quat(r).row(1);
            let (mut all, mut sup) = (f32::INFINITY, f32::INFINITY);
            for k in (0..posed.vertices.len()).step_by(3) {
                let y = up.dot(posed.vertices[k] - p);
                all = all.min(y);
                if mask[k] {
                    sup = sup.min(y);
                }
            }
            let moved = ax.sin().abs() * reach.z + az.sin().abs() * reach.x;
            let cost = (sup - all) + 0.5 * moved;
            if cost < best.0 {
                best = (cost, r);
            }
        }
    }
    best.1
}

/// Whether a sample's contacts make sense.
fn check(built: &Built, family: &str, f: &FeatureMap, regions: &[Region]) -> Result<(), Reject> {
    for e in &built.expect {
        let n = (0..regions.len())
            .filter(|&i| {
                f.contact[i] && e.regions.contains(&regions[i]) && e.classes.contains(&f.class[i])
            })
            .count();
        if n < e.min {
            return Err(e.reason);
        }
    }
    let no_head = matches!(family, "standing" | "walking" | "kneeling" | "sitting_floor");
    if no_head && (0..regions.len()).any(|i| f.contact[i] && regions[i] == Region::Head) {
        return Err("head contact");
    }
    if f.distance.iter().any(|d| *d < -(build::PENETRATION + 0.02)) {
        return Err("penetration");
    }
    Ok(())
}
