//! Why a body was not placed, as data: the figures of the best placement that failed the
//! check, against the limits it failed, so that a caller can report or act on them.

use super::check::{Check, DEEP};
use serde::Serialize;
use std::fmt;

/// Why [`place_one`](super::place_one) placed nothing.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Refusal {
    /// Placements were found, but none passed the full-resolution check.
    FailedCheck {
        /// How many distinct placements the search found (with the first map).
        found: usize,
        /// The energy of the best of them.
        energy: f32,
        /// Its check.
        check: Check,
        /// The least share of the body that had to be free of the scene.
        min_non_collision: f32,
        /// The largest share of the body allowed deeper than [`DEEP`].
        max_deep: f32,
        /// How many feature maps were tried (the figures are the first's).
        maps_tried: usize,
    },
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::FailedCheck {
                found,
                energy,
                check: c,
                min_non_collision,
                max_deep,
                maps_tried,
            } => {
                let rests = match (c.contact > 0.0, c.supported) {
                    (false, _) => "touches nothing",
                    (true, false) => "does not rest on anything",
                    (true, true) => "rests on the scene",
                };
                write!(
                    f,
                    "no placement passed the check: the best of {found} found (energy {energy:.4}) \
                     {rests}, leaves {:.1}% of the body free of the scene (at least {:.1}% \
                     needed), has {:.1}% deeper than {} cm inside it (at most {:.1}%) and {} \
                     vertices inside other people (tried with {maps_tried} feature maps; the \
                     figures are the first's)",
                    100.0 * c.non_collision,
                    100.0 * min_non_collision,
                    100.0 * c.deep,
                    DEEP * 100.0,
                    100.0 * max_deep,
                    c.overlapping_vertices
                )
            }
        }
    }
}
