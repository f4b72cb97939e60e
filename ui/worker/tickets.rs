//! Tickets: the newest job per slot (a body, the population, the scene). A job polls its
//! ticket to learn that a newer one superseded it (a body grabbed again, a cancel).

use std::collections::HashMap;
use std::sync::Mutex;

/// The slot of the population job in [`Tickets`].
pub const POPULATE_SLOT: u64 = u64::MAX;
/// The slot of scene loading in [`Tickets`].
pub const SCENE_SLOT: u64 = u64::MAX - 1;
/// The slot of the suggestion job in [`Tickets`].
pub const SUGGEST_SLOT: u64 = u64::MAX - 2;
/// Salt of the sampling slots, so a sample job and a refine job of one body do not cancel
/// each other.
pub const SAMPLE_SALT: u64 = 0x5a5a_0000_0000_0000;

/// The newest ticket per slot (a body id, or one of the job slots). Jobs poll it to learn
/// that they were superseded; the lock is held for a map lookup only.
#[derive(Debug, Default)]
pub struct Tickets {
    latest: Mutex<HashMap<u64, u64>>,
    counter: std::sync::atomic::AtomicU64,
}

impl Tickets {
    /// A new ticket for `slot`; jobs holding older ones for it stop.
    pub fn bump(&self, slot: u64) -> u64 {
        let t = self.counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).insert(slot, t);
        t
    }

    /// Whether `ticket` is still the newest for `slot`.
    pub fn is_current(&self, slot: u64, ticket: u64) -> bool {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).get(&slot) == Some(&ticket)
    }

    /// The newest ticket of `slot`, if it has one.
    pub(super) fn latest(&self, slot: u64) -> Option<u64> {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).get(&slot).copied()
    }
}
