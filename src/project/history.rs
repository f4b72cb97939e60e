//! Undo and redo of the project document: whole-document snapshots, with the steps of one drag
//! merged into one.

use super::Project;
use std::collections::VecDeque;

/// Undo and redo of whole-document snapshots.
///
/// Call [`History::record`] with the document as it is *before* each edit; [`History::undo`]
/// swaps the current document for the snapshot. A drag records with
/// [`History::record_coalesced`] on every step and becomes one undo step.
#[derive(Debug, Clone)]
pub struct History {
    limit: usize,
    undo: VecDeque<Entry>,
    redo: Vec<Entry>,
    /// The key and label of the newest undo entry while later edits may merge into it.
    coalescing: Option<(u64, String)>,
}

/// A snapshot and the label of the edit that came after it.
#[derive(Debug, Clone)]
struct Entry {
    label: String,
    snapshot: Project,
}

impl History {
    /// An empty history that keeps the newest `limit` undo steps (0 keeps none).
    pub fn new(limit: usize) -> History {
        History { limit, undo: VecDeque::new(), redo: Vec::new(), coalescing: None }
    }

    /// Records the document before an edit named `label` ("Move body", "Set class"); clears the
    /// redo steps and drops the oldest undo step beyond the limit.
    pub fn record(&mut self, before: &Project, label: &str) {
        self.coalescing = None;
        self.push(before, label);
    }

    /// Like [`History::record`], except that nothing is recorded when the newest undo step was
    /// recorded here with the same `key` and `label` and nothing came between (no other
    /// record, undo, redo or [`History::break_coalescing`]): the steps of one drag undo together.
    pub fn record_coalesced(&mut self, before: &Project, label: &str, key: u64) {
        if let Some((k, l)) = &self.coalescing
            && *k == key
            && l == label
            && !self.undo.is_empty()
        {
            return;
        }
        self.push(before, label);
        self.coalescing = Some((key, label.to_string()));
    }

    /// Ends a coalesced edit (the drag was released): the next coalesced record is a new step.
    pub fn break_coalescing(&mut self) {
        self.coalescing = None;
    }

    fn push(&mut self, before: &Project, label: &str) {
        self.redo.clear();
        self.undo.push_back(Entry { label: label.to_string(), snapshot: before.clone() });
        while self.undo.len() > self.limit {
            self.undo.pop_front();
        }
    }

    /// Puts back the document from before the newest edit and returns that edit's label.
    pub fn undo(&mut self, current: &mut Project) -> Option<String> {
        let entry = self.undo.pop_back()?;
        self.coalescing = None;
        let redo = std::mem::replace(current, entry.snapshot);
        self.redo.push(Entry { label: entry.label.clone(), snapshot: redo });
        Some(entry.label)
    }

    /// Applies again the newest undone edit and returns its label.
    pub fn redo(&mut self, current: &mut Project) -> Option<String> {
        let entry = self.redo.pop()?;
        self.coalescing = None;
        let undo = std::mem::replace(current, entry.snapshot);
        self.undo.push_back(Entry { label: entry.label.clone(), snapshot: undo });
        Some(entry.label)
    }

    /// Whether there is an edit to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is an undone edit to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The label of the edit [`History::undo`] would undo ("Undo Move body").
    pub fn undo_label(&self) -> Option<&str> {
        self.undo.back().map(|e| e.label.as_str())
    }

    /// The label of the edit [`History::redo`] would redo.
    pub fn redo_label(&self) -> Option<&str> {
        self.redo.last().map(|e| e.label.as_str())
    }

    /// Forgets every step (a project was opened or created).
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
        self.coalescing = None;
    }
}
