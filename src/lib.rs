//! # posa: populate 3D rooms with people whose contacts make sense
//!
//! The headless engine behind the `posa` editor and CLI: a posable body model, scenes with
//! semantics, POSA feature maps, the cVAE, placement and export. This crate never depends on egui
//! or wgpu; the editor lives in `ui/` and is compiled into the binary only.
//!
//! ## The world frame
//! One frame for the whole project, glTF's: **right-handed, +Y up, metres, radians**. A body at
//! rest faces **+Z** with its left side towards **+X** (SMPL-X's convention). Everything that comes
//! from elsewhere (the z-up default body data, z-up scenes, centimetre files) is converted once, at
//! load, by [`frame`]; nothing downstream converts again.
//!
//! ## Data flow
//! See `ARCHITECTURE.md` at the repository root.
#![deny(missing_docs)]

pub mod atomic;
pub mod body;
pub mod bvh;
pub mod demo_room;
pub mod export;
pub mod features;
pub mod fit;
pub mod frame;
#[doc(hidden)]
pub mod fuzzing;
pub mod math;
pub mod mesh;
pub mod meshes;
pub mod model;
pub mod npz;
pub mod place;
pub mod pose;
pub mod project;
pub mod render;
pub mod scene;
pub mod sdf;
pub mod seed;
pub mod synth;
pub mod texture;
