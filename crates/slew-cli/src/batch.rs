//! `slew solve --batch PROBLEMS.jsonl [--kind K]`: many problems, solved in
//! parallel on every core, one compact JSON answer per line in input order.
//!
//! Each non-blank input line is one problem, in one of three shapes:
//!
//! * a JSON string: the TOML text of a problem file;
//! * `{"problem_toml": "<TOML text>", "kind": "zvd"}` (`kind` optional);
//! * a JSON object in the problem-file schema (`{"system": {...}, "limits": {...},
//!   "move": {...}, "design": {...}}`).
//!
//! The kind of a line is its own `kind`, else `--kind`, else `sampled:H` when the
//! problem has `design.sample_period = H`, else time-optimal. The answer is the JSON
//! of `slew solve --json` for that problem (a Solution, or a designed command for
//! other kinds) on one line; a line that fails is answered by
//! `{"error": {"kind": ..., "message": ..., "line": N}}`. Blank lines are skipped (no
//! answer). Exit status 0 when every line solved, 2 when any did not. A progress
//! line is drawn on stderr when stderr is a terminal.

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use serde::Deserialize;
use serde_json::{json, Value};
use slew_solver::{solve, Problem};

/// The `{"problem_toml": ..., "kind": ...}` shape of a line.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlLine {
    problem_toml: String,
    #[serde(default)]
    kind: Option<String>,
}

/// A line's failure: (kind, message).
type LineError = (String, String);

/// Parses one line into a problem and the kind it asks for.
fn parse_line(text: &str) -> Result<(Problem, Option<String>), LineError> {
    let parse = |m: String| ("parse".to_string(), m);
    let value: Value =
        serde_json::from_str(text).map_err(|e| parse(format!("line is not JSON: {e}")))?;
    let from_toml =
        |t: &str| Problem::from_toml_str(t).map_err(|e| (e.kind().into(), e.to_string()));
    match value {
        Value::String(toml) => Ok((from_toml(&toml)?, None)),
        Value::Object(ref map) if map.contains_key("problem_toml") => {
            let line: TomlLine =
                serde_json::from_value(value).map_err(|e| parse(format!("problem file: {e}")))?;
            Ok((from_toml(&line.problem_toml)?, line.kind))
        }
        Value::Object(_) => {
            let p = Problem::from_json_str(text).map_err(|e| (e.kind().into(), e.to_string()))?;
            Ok((p, None))
        }
        _ => Err(parse(
            "a line must be a JSON string (TOML text), {\"problem_toml\": ...} or a problem object"
                .into(),
        )),
    }
}

/// Solves or designs one line; the answer's JSON value.
fn answer(text: &str, default_kind: Option<&str>) -> Result<Value, LineError> {
    let (problem, kind) = parse_line(text)?;
    let kind = kind
        .or_else(|| default_kind.map(str::to_string))
        .or_else(|| problem.design.sample_period.map(|h| format!("sampled:{h}")))
        .filter(|k| k != "time-optimal");
    let encode = |e: serde_json::Error| ("encode".to_string(), e.to_string());
    match kind {
        None => {
            let sol = solve(&problem).map_err(|e| (e.kind().to_string(), e.to_string()))?;
            serde_json::to_value(&sol).map_err(encode)
        }
        Some(k) => {
            let kind: slew_design::CommandKind = k
                .parse()
                .map_err(|e| ("kind".to_string(), format!("{e}")))?;
            let d = slew_design::design(&problem, &kind)
                .map_err(|e| ("design".to_string(), e.to_string()))?;
            serde_json::to_value(&d).map_err(encode)
        }
    }
}

/// Runs the batch; see the module docs for the format and exit status.
pub fn run(path: &Path, default_kind: Option<&str>) -> ExitCode {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("slew: cannot read {}: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    // (1-based line number, text) of the non-blank lines.
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 1, l))
        .collect();
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(lines.len().max(1));
    let next = AtomicUsize::new(0);
    let progress = std::io::stderr().is_terminal();
    let mut failed = 0usize;
    let (tx, rx) = mpsc::channel::<(usize, String, bool)>();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let tx = tx.clone();
            let (next, lines) = (&next, &lines);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(number, line)) = lines.get(i) else {
                    break;
                };
                let (out, ok) = match answer(line, default_kind) {
                    Ok(v) => (v.to_string(), true),
                    Err((kind, message)) => (
                        json!({ "error": { "kind": kind, "message": message, "line": number } })
                            .to_string(),
                        false,
                    ),
                };
                if tx.send((i, out, ok)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        // Print answers in input order as they complete.
        let mut pending = BTreeMap::new();
        let mut printed = 0usize;
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        for (i, answer, ok) in rx {
            if !ok {
                failed += 1;
            }
            pending.insert(i, answer);
            while let Some(a) = pending.remove(&printed) {
                let _ = writeln!(out, "{a}");
                printed += 1;
            }
            if progress {
                eprint!("\rslew: {printed}/{} solved", lines.len());
            }
        }
        let _ = out.flush();
        if progress {
            eprintln!();
        }
    });
    if failed > 0 {
        eprintln!(
            "slew: {failed} of {} problems not solved (see their error lines)",
            lines.len()
        );
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOML: &str = "[system]\nnum = [1.0]\nden = [1.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.5\n";

    #[test]
    fn the_three_line_shapes_parse_to_the_same_problem() {
        let a = parse_line(&serde_json::to_string(TOML).unwrap()).unwrap();
        let b = parse_line(&json!({ "problem_toml": TOML, "kind": "zvd" }).to_string()).unwrap();
        let c = parse_line(
            &json!({"system": {"num": [1.0], "den": [1.0, 0.0]}, "limits": {"u_min": -1.0, "u_max": 1.0}, "move": {"dy": 0.5}})
                .to_string(),
        )
        .unwrap();
        assert_eq!(a.0, b.0);
        assert_eq!(a.0, c.0);
        assert_eq!(b.1.as_deref(), Some("zvd"));
        assert!(parse_line("[1, 2]").is_err());
        assert_eq!(parse_line("{not json").unwrap_err().0, "parse");
    }
}
