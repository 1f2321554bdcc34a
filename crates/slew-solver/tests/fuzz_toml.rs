//! `Problem::from_toml_str` (then `validate` and, for what validates, building the model) on
//! text from a peer or a user: never a panic; a refusal is a typed [`SolveError`] with a
//! stable kind.
//!
//! Inputs (`SLEW_FUZZ_CASES`, default 2000, sets `N`): [`arbitrary_text`] N arbitrary strings
//! (any chars, and TOML-looking lines); [`mutated_problem_files`] N mutations of the shipped
//! problem files `config/*.toml` (a number replaced by an edge value such as `nan`, `-inf`,
//! `1e308`, `-0.0` or an integer out of range, a line deleted or repeated, a char replaced, the
//! text cut), 1 to 3 mutations per input.

use std::path::Path;

use proptest::prelude::*;
use proptest::sample::Index;
use slew_fuzz::{cases, delete_line, replace_number, runner};
use slew_solver::{Problem, SolveError};

/// The problem files of `config/` (those with a `[system]` table).
fn problem_files() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| std::fs::read_to_string(e.ok()?.path()).ok())
        .filter(|t| t.contains("\n[system]") || t.starts_with("[system]"))
        .collect();
    out.sort();
    assert!(out.len() >= 10, "{} problem files", out.len());
    out
}

/// One mutation of TOML text.
#[derive(Clone, Debug)]
enum Mutation {
    Number(Index, Index),
    DeleteLine(Index),
    RepeatLine(Index),
    ReplaceChar(Index, char),
    Cut(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::Number(a, b)),
        1 => any::<Index>().prop_map(Mutation::DeleteLine),
        1 => any::<Index>().prop_map(Mutation::RepeatLine),
        1 => (any::<Index>(), any::<char>()).prop_map(|(i, c)| Mutation::ReplaceChar(i, c)),
        1 => any::<Index>().prop_map(Mutation::Cut),
    ]
}

fn apply(t: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = t.lines().collect();
    match m {
        Mutation::Number(which, value) => replace_number(t, *which, *value),
        Mutation::DeleteLine(i) => delete_line(t, *i),
        Mutation::RepeatLine(i) if !lines.is_empty() => {
            let k = i.index(lines.len());
            let mut l = lines.clone();
            l.insert(k, lines[k]);
            l.join("\n")
        }
        Mutation::ReplaceChar(i, c) => {
            let cs: Vec<char> = t.chars().collect();
            if cs.is_empty() {
                return t.to_string();
            }
            let k = i.index(cs.len());
            let mut cs = cs;
            cs[k] = *c;
            cs.into_iter().collect()
        }
        Mutation::Cut(i) => t.chars().take(i.index(t.chars().count() + 1)).collect(),
        _ => t.to_string(),
    }
}

/// Parse, validate and build the model: `Ok` or a `SolveError` with one of the stable kinds.
fn parsed_or_refused(text: &str) -> Result<(), TestCaseError> {
    let check = |r: Result<(), SolveError>| -> Result<(), TestCaseError> {
        if let Err(e) = r {
            prop_assert!(SolveError::KINDS.contains(&e.kind()), "kind {:?}", e.kind());
            prop_assert!(!e.to_string().is_empty());
        }
        Ok(())
    };
    match Problem::from_toml_str(text) {
        Err(e) => check(Err(e)),
        Ok(p) => match p.validate() {
            Err(e) => check(Err(e)),
            Ok(()) => check(p.system.to_model().map(|_| ()).map_err(SolveError::from)),
        },
    }
}

#[test]
fn arbitrary_text() {
    let line = prop_oneof![
        "\\PC{0,40}",
        "\\[(system|limits|move|design)\\]",
        "(u_min|u_max|dy|dc_gain|zeros|modes|num|den|hz|zeta) = [-0-9.eE]{1,8}",
        "modes = \\[\\{ hz = [-0-9.na]{1,6}, zeta = [-0-9.inf]{1,6} \\}\\]",
    ];
    let s = prop::collection::vec(line, 0..12).prop_map(|l| l.join("\n"));
    runner(cases()).run(&s, |t| parsed_or_refused(&t)).unwrap();
}

#[test]
fn mutated_problem_files() {
    let files = problem_files();
    let s = (any::<Index>(), prop::collection::vec(mutation(), 1..=3));
    runner(cases())
        .run(&s, |(f, ms)| {
            let mut t = files[f.index(files.len())].clone();
            for m in &ms {
                t = apply(&t, m);
            }
            parsed_or_refused(&t)
        })
        .unwrap();
}
