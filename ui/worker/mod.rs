//! The background worker: it owns the library's heavy objects (the model, the scene's BVH and
//! signed distance field, the occupants of placed bodies) and does everything slow — loading
//! and building fields, sampling feature maps, refining placements, populating — on its own
//! thread. The UI sends [`Command`]s and reads [`Event`]s; it never waits and never locks the
//! worker's state. A newer ticket for the same slot (a body grabbed again, a cancel) stops the
//! job that holds the older one. A panic in a job is caught and reported as an event.
//!
//! The [`Command`]s and [`Event`]s are in [`command`] and [`event`], the tickets in
//! [`tickets`], the jobs the worker thread runs in [`jobs`].

mod command;
mod event;
mod jobs;
mod tickets;

pub use command::{BodyModel, Command, Other};
#[cfg(test)]
pub use event::contact_summary;
pub use event::{Event, MapSample};
pub use tickets::{POPULATE_SLOT, SAMPLE_SALT, SCENE_SLOT, SUGGEST_SLOT, Tickets};

use jobs::State;
use posa::body::DefaultBody;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};

/// The UI's handle on the worker.
pub struct Worker {
    commands: Sender<Command>,
    events: Receiver<Event>,
    /// Tickets shared with the worker.
    pub tickets: Arc<Tickets>,
}

/// Lowers the calling thread's scheduling priority by 10 nice levels (Linux; elsewhere
/// nothing). A thread starts with its creator's value.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread, no memory is passed
    unsafe {
        let tid = libc::gettid() as libc::id_t;
        let now = libc::getpriority(libc::PRIO_PROCESS, tid);
        libc::setpriority(libc::PRIO_PROCESS, tid, (now + 10).min(19));
    }
}

impl Worker {
    /// Starts the worker thread. `wake` is called after each event (the app's repaint request).
    pub fn spawn(body: Arc<DefaultBody>, wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let (commands, rx) = channel::<Command>();
        let (events_tx, events) = channel::<Event>();
        let tickets = Arc::new(Tickets::default());
        let t = tickets.clone();
        std::thread::Builder::new()
            .name("posa worker".into())
            .spawn(move || {
                let mut state = State::new(body, t, events_tx, wake);
                // the worker's own pool, below the UI's priority: a refinement yields the cores
                // to the UI thread and the rasteriser when they need them
                let pool = rayon::ThreadPoolBuilder::new()
                    .thread_name(|i| format!("posa worker {i}"))
                    .start_handler(|_| lower_priority())
                    .build();
                match pool {
                    Ok(pool) => pool.install(|| state.run(rx)),
                    Err(_) => state.run(rx),
                }
            })
            .expect("spawning a thread");
        Self { commands, events, tickets }
    }

    /// Sends a command (a stopped worker is reported by [`Worker::poll`]).
    pub fn send(&self, command: Command) {
        let _ = self.commands.send(command);
    }

    /// The events that arrived since the last call.
    pub fn poll(&self) -> Vec<Event> {
        let mut out = Vec::new();
        loop {
            match self.events.try_recv() {
                Ok(e) => out.push(e),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    out.push(Event::Failed {
                        id: None,
                        ticket: 0,
                        message: "the worker stopped; restart the editor".into(),
                    });
                    break;
                }
            }
        }
        out
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The nice value in a `/proc/.../stat` file.
    fn nice_in(stat: &std::path::Path) -> i64 {
        let stat = std::fs::read_to_string(stat).unwrap();
        // after the name in parentheses: state is field 3, nice field 19
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        rest.split(' ').nth(16).unwrap().parse().unwrap()
    }

    /// The nice value of each thread of this process whose name starts with `prefix`.
    fn nice_of_threads(prefix: &str) -> Vec<i64> {
        let mut out = Vec::new();
        for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
            let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
            if comm.starts_with(prefix) {
                out.push(nice_in(&task.path().join("stat")));
            }
        }
        out
    }

    #[test]
    fn the_worker_pool_runs_below_the_ui_priority() {
        let body = Arc::new(DefaultBody::bundled().unwrap());
        let _worker = Worker::spawn(body, Arc::new(|| {}));
        let t0 = std::time::Instant::now();
        let mut nice = Vec::new();
        while nice.is_empty() && t0.elapsed().as_secs() < 20 {
            std::thread::sleep(std::time::Duration::from_millis(20));
            nice = nice_of_threads("posa worker ");
        }
        assert!(!nice.is_empty(), "no worker pool threads");
        // the thread that started it (the UI's, here the test's) keeps its priority
        let own = nice_in(std::path::Path::new("/proc/thread-self/stat"));
        assert!(nice.iter().all(|&n| n == (own + 10).min(19)), "{nice:?}, own {own}");
    }
}
