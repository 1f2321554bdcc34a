//! The solved commands the service keeps, by id (bounded, oldest dropped first).

use std::collections::VecDeque;

use slew_msgs::Solution;

/// Kept solutions, by id, bounded.
#[derive(Debug, Default)]
pub struct SolutionStore {
    keep: usize,
    items: VecDeque<Solution>,
}

impl SolutionStore {
    pub fn new(keep: usize) -> Self {
        SolutionStore {
            keep: keep.max(1),
            items: VecDeque::new(),
        }
    }

    /// Keep `s`, dropping the oldest beyond the bound.
    pub fn insert(&mut self, s: Solution) {
        self.items.retain(|x| x.command_id != s.command_id);
        self.items.push_back(s);
        while self.items.len() > self.keep {
            self.items.pop_front();
        }
    }

    pub fn get(&self, id: &str) -> Option<&Solution> {
        self.items.iter().find(|s| s.command_id == id)
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}
