//! What the UI asks of the worker: the [`Command`]s and what they carry.

use posa::body::{Body, BodyParams};
use posa::place::populate::Request;
use posa::scene::ImportOptions;
use std::path::PathBuf;
use std::sync::Arc;

/// A body already in the scene, as an obstacle for the one being placed.
#[derive(Debug, Clone, PartialEq)]
pub struct Other {
    /// The body's id.
    pub id: u64,
    /// Its placed parameters.
    pub params: BodyParams,
}

/// What the UI asks of the worker.
#[derive(Debug, Clone)]
pub enum Command {
    /// Import a scene, fix labels by hand, build (or read the cached) BVH and field.
    LoadScene {
        /// The file.
        path: PathBuf,
        /// Import options.
        import: ImportOptions,
        /// (part name, class id) fixed by hand.
        labels: Vec<(String, u8)>,
        /// Ticket in [`SCENE_SLOT`](super::SCENE_SLOT).
        ticket: u64,
    },
    /// Sample a map for a body and refine its placement from where it is.
    Refine {
        /// The body's id (its ticket slot).
        id: u64,
        /// The ticket.
        ticket: u64,
        /// The body as it stands now.
        request: Request,
        /// The other bodies.
        others: Vec<Other>,
        /// The seed of its feature map.
        map_seed: u64,
        /// Also refine the pose.
        optimise_pose: bool,
    },
    /// Search for placements of a body in a disc around where it stands (the population
    /// search, local), keeping the alternatives.
    SearchNear {
        /// The body's id (its ticket slot).
        id: u64,
        /// The ticket.
        ticket: u64,
        /// The body as it stands now.
        request: Request,
        /// The other bodies.
        others: Vec<Other>,
        /// The seed of its feature map.
        map_seed: u64,
        /// Centre x, centre z and radius of the disc (metres).
        region: [f32; 3],
    },
    /// Sample `seeds.len()` maps for a body (the strip to choose from), one per seed.
    Sample {
        /// The body's id.
        id: u64,
        /// The ticket (in slot `id ^ SAMPLE_SALT`).
        ticket: u64,
        /// The body's parameters.
        params: BodyParams,
        /// One map per seed.
        seeds: Vec<u64>,
    },
    /// Place bodies automatically (the population search).
    Populate {
        /// Ticket in [`POPULATE_SLOT`](super::POPULATE_SLOT).
        ticket: u64,
        /// The bodies to place, with the ids they will get.
        requests: Vec<(u64, Request)>,
        /// Bodies already there.
        others: Vec<Other>,
        /// The run's seed.
        seed: u64,
        /// What varies between the people (shape, pose), seeded by `seed`.
        variety: posa::pose::variety::Variety,
    },
    /// Fill one scene part's seats and beds, one person per place ("Fill this part").
    Fill {
        /// Ticket in [`POPULATE_SLOT`](super::POPULATE_SLOT).
        ticket: u64,
        /// The part.
        target: posa::place::fill::Target,
        /// The poses to fill it with (sitters for seats, liers for beds).
        requests: Vec<Request>,
        /// Bodies already there.
        others: Vec<Other>,
        /// The run's seed.
        seed: u64,
    },
    /// Rank library poses at a spot ("what would a person do here?").
    Suggest {
        /// Ticket in [`SUGGEST_SLOT`](super::SUGGEST_SLOT).
        ticket: u64,
        /// The spot on the scene.
        at: glam::Vec3,
        /// The poses to rank.
        requests: Vec<Request>,
        /// Bodies already there.
        others: Vec<Other>,
    },
    /// Make every body of this body model (the model runs on it through its correspondence
    /// with the default body).
    SetBody {
        /// The body model.
        body: BodyModel,
    },
    /// Give a scene part a class by hand.
    Relabel {
        /// The part's index.
        part: usize,
        /// The class id.
        class: u8,
    },
    /// Panic on purpose (tests that a panic is caught).
    #[cfg(test)]
    Panic,
}

/// A body model in a [`Command`] (shown by its name).
#[derive(Clone)]
pub struct BodyModel(pub Arc<dyn Body>);

impl std::fmt::Debug for BodyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "BodyModel({:?}, {} vertices)", self.0.name(), self.0.vertex_count())
    }
}
