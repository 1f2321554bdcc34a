//! What the fuzz tests of the workspace share (`fuzz_cdr`, `fuzz_toml`, `fuzz_peer`,
//! `fuzz_mcap`): how many cases a test runs, the proptest runner they run in, and the mutations
//! of TOML text (problem and scenario files) they feed to the parsers.
//!
//! A dev-dependency only: no crate of the product depends on it.

use std::ops::Range;

use proptest::sample::Index;
use proptest::test_runner::{Config, TestRunner};

/// The base number of cases of a fuzz test: `SLEW_FUZZ_CASES`, default 2000. A test that does
/// more per case runs a fraction of it (and says so in its file's doc).
pub fn cases() -> u32 {
    std::env::var("SLEW_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

/// A runner of `cases` cases (at least one) that persists no failures: a failing input is
/// reported (shrunk) in the test's output, nothing is written next to the sources.
pub fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases: cases.max(1),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Values a number of a TOML file is replaced with: NaN, the infinities, zero and minus zero,
/// the extremes and the subnormals of `f64`, integers just out of the `u32`, `i64` and `u64`
/// ranges, and values of another type.
pub const EDGE: [&str; 17] = [
    "nan",
    "-nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "1e9",
    "4294967296",
    "-9223372036854775809",
    "18446744073709551616",
    "\"x\"",
    "[]",
];

/// Byte ranges of the number tokens of `t`: a digit, or `-`/`+` and a digit, not inside a
/// word, up to the first byte that is not alphanumeric, `.`, `-` or `+`.
pub fn numbers(t: &str) -> Vec<Range<usize>> {
    let b = t.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || (matches!(b[i], b'-' | b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        if starts && (i == 0 || !b[i - 1].is_ascii_alphanumeric() && b[i - 1] != b'_') {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_alphanumeric() || matches!(b[i], b'.' | b'-' | b'+'))
            {
                i += 1;
            }
            out.push(s..i);
        } else {
            i += 1;
        }
    }
    out
}

/// `t` with its `which`-th number token ([`numbers`]) replaced by the `value`-th of [`EDGE`];
/// `t` unchanged when it has no number.
pub fn replace_number(t: &str, which: Index, value: Index) -> String {
    let ns = numbers(t);
    if ns.is_empty() {
        return t.to_string();
    }
    let r = ns[which.index(ns.len())].clone();
    format!(
        "{}{}{}",
        &t[..r.start],
        EDGE[value.index(EDGE.len())],
        &t[r.end..]
    )
}

/// `t` without its `which`-th line (lines joined with `\n`); `t` unchanged when it has none.
pub fn delete_line(t: &str, which: Index) -> String {
    let mut lines: Vec<&str> = t.lines().collect();
    if lines.is_empty() {
        return t.to_string();
    }
    lines.remove(which.index(lines.len()));
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_whole_tokens_outside_words() {
        let t = "a = 1.5e-3\nb_2 = [-4, +5]\nx3 = 7";
        let got: Vec<&str> = numbers(t).into_iter().map(|r| &t[r]).collect();
        assert_eq!(got, ["1.5e-3", "-4", "+5", "7"]);
    }

    #[test]
    fn mutations_change_one_token_or_line_or_nothing() {
        use proptest::prelude::*;
        runner(200)
            .run(&(any::<Index>(), any::<Index>()), |(a, b)| {
                prop_assert_eq!(replace_number("a = b", a, b), "a = b");
                prop_assert_eq!(delete_line("", a), "");
                let d = delete_line("a\nb\nc", a);
                prop_assert!(["b\nc", "a\nc", "a\nb"].contains(&d.as_str()), "{}", d);
                let r = replace_number("x = 1\ny = 2", a, b);
                prop_assert!(
                    EDGE.iter()
                        .any(|e| r == format!("x = {e}\ny = 2") || r == format!("x = 1\ny = {e}")),
                    "{}",
                    r
                );
                Ok(())
            })
            .unwrap();
    }
}
