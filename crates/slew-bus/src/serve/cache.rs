//! The solution cache: solved commands by normalised request, least recently used dropped
//! first.
//!
//! The key of a request is its command kind (as [`CommandKind`] prints it) and its problem
//! after parsing, written back as TOML ([`normalised_key`]): two texts that differ only in
//! layout, comments, key order or number spelling (`1.0` / `1e0`) share an entry. A second,
//! exact index maps the request's raw `(method, text)` to its key for texts of at most
//! [`MAX_ALIAS_BYTES`], so that a repeated request is found before it is parsed (the node
//! looks there on its receive path, without a worker). Only solutions are kept (a failing
//! problem is cheap to refuse again, or is a timeout that is not a property of the problem).
//!
//! Neighbours: the solver's own answer of each time-optimal-family request is also kept under
//! its [`neighbour_key`] (the key with the move set to 0: the same system, limits, design and
//! kind), the latest of each, at most `capacity` of them, least recently used dropped first. A
//! request that misses the cache but has a neighbour is solved by continuation from it
//! ([`slew_solver::solve_near`]: the same answer as a cold solve, checked the same way, in a
//! fraction of the time where the switch structure persists; its notes say it was continued).
//!
//! Bounds: `capacity` entries; each entry keeps at most [`MAX_ALIASES`] raw texts of at most
//! [`MAX_ALIAS_BYTES`] bytes, so the cache holds at most `capacity` solutions plus
//! `capacity x MAX_ALIASES x MAX_ALIAS_BYTES` bytes of text.

use std::collections::HashMap;

use slew_design::CommandKind;
use slew_msgs::Solution;
use slew_solver::Problem;

/// Largest raw text the exact index keeps (bytes).
pub const MAX_ALIAS_BYTES: usize = 16 * 1024;
/// Raw texts kept per entry.
pub const MAX_ALIASES: usize = 4;

/// The normalised key of a request: the kind, a newline, the problem as TOML. `None` if the
/// problem cannot be written back (it is then not cached).
pub fn normalised_key(problem: &Problem, kind: &CommandKind) -> Option<String> {
    toml::to_string(problem)
        .ok()
        .map(|t| format!("{kind}\n{t}"))
}

/// The key of the requests whose answers continue into each other: [`normalised_key`] of the
/// problem with `motion.dy` = 0.
pub fn neighbour_key(problem: &Problem, kind: &CommandKind) -> Option<String> {
    let mut p = problem.clone();
    p.motion.dy = 0.0;
    normalised_key(&p, kind)
}

/// Remove and return the value of `map` whose `used` stamp is the oldest.
fn pop_least_recent<V>(map: &mut HashMap<String, V>, used: impl Fn(&V) -> u64) -> Option<V> {
    let oldest = map.iter().min_by_key(|(_, v)| used(v))?.0.clone();
    map.remove(&oldest)
}

#[derive(Debug)]
struct Entry {
    solution: Solution,
    used: u64,
    aliases: Vec<(String, String)>,
}

/// A bounded LRU of solutions (module doc).
#[derive(Debug, Default)]
pub struct SolutionCache {
    capacity: usize,
    clock: u64,
    entries: HashMap<String, Entry>,
    by_text: HashMap<(String, String), String>,
    /// The solver's latest answer per [`neighbour_key`], with when it was last used.
    neighbours: HashMap<String, (u64, slew_solver::Solution)>,
}

impl SolutionCache {
    /// A cache of `capacity` entries (0: nothing is kept).
    pub fn new(capacity: usize) -> Self {
        SolutionCache {
            capacity,
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    fn touch(&mut self, key: &str) -> Option<&Solution> {
        self.clock += 1;
        let clock = self.clock;
        self.entries.get_mut(key).map(|e| {
            e.used = clock;
            &e.solution
        })
    }

    /// The solution of the exact request `(method, text)`, if cached.
    pub fn get_text(&mut self, method: &str, text: &str) -> Option<Solution> {
        if text.len() > MAX_ALIAS_BYTES {
            return None;
        }
        let key = self
            .by_text
            .get(&(method.to_string(), text.to_string()))?
            .clone();
        self.touch(&key).cloned()
    }

    /// The solution of the normalised request `key`, if cached; the raw `(method, text)` is
    /// remembered as one more spelling of it.
    pub fn get(&mut self, key: &str, method: &str, text: &str) -> Option<Solution> {
        let found = self.touch(key).cloned()?;
        self.alias(key, method, text);
        Some(found)
    }

    /// Keep `solution` under `key` (and its raw spelling), dropping the least recently used
    /// entry beyond the capacity.
    pub fn insert(&mut self, key: String, method: &str, text: &str, solution: Solution) {
        if self.capacity == 0 {
            return;
        }
        self.clock += 1;
        let entry = Entry {
            solution,
            used: self.clock,
            aliases: Vec::new(),
        };
        if let Some(old) = self.entries.insert(key.clone(), entry) {
            if let Some(e) = self.entries.get_mut(&key) {
                e.aliases = old.aliases;
            }
        }
        self.alias(&key, method, text);
        while self.entries.len() > self.capacity {
            let Some(e) = pop_least_recent(&mut self.entries, |e| e.used) else {
                break;
            };
            for a in e.aliases {
                self.by_text.remove(&a);
            }
        }
    }

    /// The solver's latest answer of a request with neighbour key `key`, if kept.
    pub fn neighbour(&mut self, key: &str) -> Option<slew_solver::Solution> {
        self.clock += 1;
        let clock = self.clock;
        self.neighbours.get_mut(key).map(|(used, s)| {
            *used = clock;
            s.clone()
        })
    }

    /// Keep `solution` as the neighbour of key `key` (replacing the one before), dropping the
    /// least recently used beyond the capacity.
    pub fn insert_neighbour(&mut self, key: String, solution: slew_solver::Solution) {
        if self.capacity == 0 {
            return;
        }
        self.clock += 1;
        self.neighbours.insert(key, (self.clock, solution));
        while self.neighbours.len() > self.capacity {
            if pop_least_recent(&mut self.neighbours, |(used, _)| *used).is_none() {
                break;
            }
        }
    }

    fn alias(&mut self, key: &str, method: &str, text: &str) {
        if text.len() > MAX_ALIAS_BYTES {
            return;
        }
        let Some(e) = self.entries.get_mut(key) else {
            return;
        };
        let raw = (method.to_string(), text.to_string());
        if e.aliases.contains(&raw) {
            return;
        }
        if e.aliases.len() >= MAX_ALIASES {
            let dropped = e.aliases.remove(0);
            self.by_text.remove(&dropped);
        }
        e.aliases.push(raw.clone());
        self.by_text.insert(raw, key.to_string());
    }
}
