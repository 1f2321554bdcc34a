//! `slew solve` end to end: every shipped problem file solves with a PMP proof,
//! and every kind of bad input gives exit status 2, one line on stderr and a
//! JSON error with the right kind.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::Command;

fn slew() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slew"))
}

/// Runs `slew ARGS`, expects exit status 0 (else fails with its stderr) and returns stdout.
fn slew_ok<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>) -> Vec<u8> {
    let args: Vec<OsString> = args.into_iter().map(|a| a.as_ref().to_owned()).collect();
    let out = slew().args(&args).output().expect("runs");
    assert!(
        out.status.success(),
        "slew {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// [`slew_ok`] with its stdout parsed as one JSON value.
fn slew_json<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>) -> serde_json::Value {
    serde_json::from_slice(&slew_ok(args)).expect("json")
}

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

/// Problem files among the configs (they have a [move] table).
fn problem_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(config_dir())
        .expect("config dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| {
            std::fs::read_to_string(p).is_ok_and(|s| s.lines().any(|l| l.trim() == "[move]"))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_problem_solves_with_a_pmp_proof() {
    let files = problem_files();
    assert!(
        files.len() >= 11,
        "expected the thesis and MACE problem files, found {files:?}"
    );
    for f in files {
        let v = slew_json([OsStr::new("solve"), f.as_os_str(), OsStr::new("--json")]);
        // a rate-limited command with amplitude holds, or a deflection-limited one (state
        // constraints), has no PMP test
        let state_constrained = v["notes"].as_array().is_some_and(|n| {
            n.iter()
                .any(|n| n.as_str().is_some_and(|n| n.contains("state constraint")))
        });
        if state_constrained {
            let ramps = v["slopes"].as_array().is_some_and(|s| !s.is_empty());
            let deflection = v["deflection"].as_array().is_some_and(|d| !d.is_empty());
            assert!(ramps || deflection, "{}", f.display());
            assert_eq!(
                v["verification"]["pmp"],
                "not_applicable",
                "{}",
                f.display()
            );
        } else {
            assert_eq!(v["verification"]["pmp"], "optimal", "{}", f.display());
        }
        let dy = std::fs::read_to_string(&f).unwrap();
        let dy: f64 = dy
            .lines()
            .find_map(|l| l.trim().strip_prefix("dy = "))
            .and_then(|s| s.parse().ok())
            .expect("dy");
        assert!(
            v["verification"]["max_residual"].as_f64().unwrap() < 1e-9 * dy.abs(),
            "{}",
            f.display()
        );
        let t = v["switch_times"].as_array().unwrap();
        assert_eq!(t[0].as_f64(), Some(0.0));
        assert_eq!(t.last().unwrap().as_f64(), v["arrival_time"].as_f64());
        assert_eq!(v["amplitudes"].as_array().unwrap().len(), t.len());
        assert!(v["solve_time_us"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn the_table_is_readable() {
    let out = slew_ok([
        OsStr::new("solve"),
        config_dir().join("spring_mass.toml").as_os_str(),
    ]);
    let s = String::from_utf8(out).unwrap();
    assert!(s.contains("arrival t_n = 1.72924"), "{s}");
    assert!(s.contains("tail after t_n"), "{s}");
    assert!(s.contains("PMP Optimal"), "{s}");
}

fn bad(name: &str, body: &str, kind: &str, needle: &str) {
    let dir = std::env::temp_dir().join(format!("slew-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, body).unwrap();
    for json in [false, true] {
        let mut cmd = slew();
        cmd.arg("solve").arg(&path);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.output().expect("runs");
        assert_eq!(
            out.status.code(),
            Some(2),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{name}: one line expected, got {err}"
        );
        assert!(err.contains(needle), "{name}: {err:?} lacks {needle:?}");
        if json {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json error");
            assert_eq!(v["error"]["kind"], kind, "{name}: {v}");
            assert!(v["error"]["message"].as_str().unwrap().contains(needle));
        }
    }
}

const LIM: &str = "[limits]\nu_min = -1.0\nu_max = 1.0\n";

#[test]
fn bad_inputs_give_their_errors() {
    bad("malformed", "[system\nnum = [1.0]", "parse", "problem file");
    bad(
        "unknown_key",
        &format!("[system]\nnum = [1.0]\nden = [1.0, 0.0]\n{LIM}[move]\ndy = 1.0\nspeed = 2\n"),
        "parse",
        "unknown field `speed`",
    );
    bad("limits", "[system]\nnum = [1.0]\nden = [1.0, 0.0]\n[limits]\nu_min = 0.5\nu_max = 1.0\n[move]\ndy = 1.0\n", "limits", "u_min < 0 < u_max");
    bad(
        "dy_zero",
        &format!("[system]\nnum = [1.0]\nden = [1.0, 0.0]\n{LIM}[move]\ndy = 0.0\n"),
        "move",
        "non-zero",
    );
    bad(
        "dy_nan",
        &format!("[system]\nnum = [1.0]\nden = [1.0, 0.0]\n{LIM}[move]\ndy = nan\n"),
        "move",
        "finite",
    );
    bad(
        "improper",
        &format!("[system]\nnum = [1.0, 0.0, 1.0]\nden = [1.0, 1.0]\n{LIM}[move]\ndy = 0.5\n"),
        "model",
        "improper",
    );
    bad(
        "empty",
        &format!("[system]\nnum = []\nden = [1.0, 1.0]\n{LIM}[move]\ndy = 0.5\n"),
        "model",
        "num polynomial is empty",
    );
    bad(
        "all_zero",
        &format!("[system]\nnum = [1.0]\nden = [0.0, 0.0]\n{LIM}[move]\ndy = 0.5\n"),
        "model",
        "den polynomial is all zero",
    );
    bad(
        "rigid_zeros",
        &format!("[system]\nnum = [1.0, 0.0, 0.0]\nden = [1.0, 1.0, 0.0]\n{LIM}[move]\ndy = 0.5\n"),
        "rigid_body_zeros",
        "rigid-body zeros",
    );
    bad(
        "unstable",
        &format!("[system]\nnum = [1.0]\nden = [1.0, -1.0]\n{LIM}[move]\ndy = 0.5\n"),
        "unstable",
        "unstable pole",
    );
    bad("robust", &format!("[system]\nmodes = [{{ hz = 1.0, zeta = 0.1 }}]\n{LIM}[move]\ndy = 0.5\n[design]\nrobust = [{{ pole = [-1.0, 5.0], extra = 1 }}]\n"), "design", "matches no model pole");
    bad(
        "unreachable",
        &format!("[system]\nnum = [1.0]\nden = [1.0, 1.0]\n{LIM}[move]\ndy = 1.5\n"),
        "move",
        "outside the open range",
    );
    bad(
        "mixed_forms",
        &format!("[system]\nnum = [1.0]\nmodes = []\n{LIM}[move]\ndy = 0.5\n"),
        "model",
        "mixed",
    );
    bad(
        "unpaired",
        &format!("[system]\npoles = [[-1.0, 2.0]]\n{LIM}[move]\ndy = 0.5\n"),
        "model",
        "conjugate",
    );
    let out = slew()
        .args(["solve", "/nonexistent/problem.toml", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["kind"], "parse");
}

#[test]
fn non_minimum_phase_zeros_are_dropped_with_a_note() {
    let dir = std::env::temp_dir().join(format!("slew-cli-nmp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("nmp.toml");
    // G = (s - 1)(s + 2) / (s (s + 1)(s + 3)): one NMP zero (3.47)
    std::fs::write(
        &path,
        format!(
            "[system]\nnum = [1.0, 1.0, -2.0]\nden = [1.0, 4.0, 3.0, 0.0]\n{LIM}[move]\ndy = 0.5\n"
        ),
    )
    .unwrap();
    let v = slew_json([OsStr::new("solve"), path.as_os_str(), OsStr::new("--json")]);
    let notes = v["notes"].as_array().unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.as_str().unwrap().contains("non-minimum-phase")),
        "{notes:?}"
    );
    // The tail uses only the minimum-phase zero at -2, and the residual on the
    // real (NMP) plant is still zero.
    let tail = v["tail"].as_array().unwrap();
    assert_eq!(tail.len(), 1);
    assert_eq!(tail[0]["zero"][0].as_f64(), Some(-2.0));
    assert!(v["verification"]["max_residual"].as_f64().unwrap() < 1e-9);
}

/// `slew solve --batch`: the three line shapes, an error line, answers in input
/// order equal to `slew solve --json` of the same problem, exit status 2 for a bad line.
#[test]
fn batch_solves_every_line_in_order() {
    let dir = std::env::temp_dir().join(format!("slew-cli-batch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spring = std::fs::read_to_string(config_dir().join("spring_mass.toml")).unwrap();
    let complex = std::fs::read_to_string(config_dir().join("ex4_3_complex_poles.toml")).unwrap();
    let object = serde_json::json!({
        "system": { "num": [1.0], "den": [1.0, 0.0] },
        "limits": { "u_min": -1.0, "u_max": 1.0 },
        "move": { "dy": 0.5 },
    });
    let good = [
        serde_json::Value::String(spring.clone()).to_string(),
        serde_json::json!({ "problem_toml": complex, "kind": "zvd" }).to_string(),
        object.to_string(),
    ];
    let path = dir.join("good.jsonl");
    std::fs::write(&path, format!("{}\n\n{}\n{}\n", good[0], good[1], good[2])).unwrap();
    let out = slew_ok([OsStr::new("solve"), OsStr::new("--batch"), path.as_os_str()]);
    let lines: Vec<serde_json::Value> = String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON answer per line"))
        .collect();
    assert_eq!(lines.len(), 3, "{lines:?}");
    // Line 1 is the spring-mass: the same answer as `slew solve --json` but its timing.
    let spring_mass = config_dir().join("spring_mass.toml");
    let mut single = slew_json([
        OsStr::new("solve"),
        spring_mass.as_os_str(),
        OsStr::new("--json"),
    ]);
    let mut first = lines[0].clone();
    single["solve_time_us"] = 0.into();
    first["solve_time_us"] = 0.into();
    assert_eq!(first, single);
    assert!((lines[0]["arrival_time"].as_f64().unwrap() - 1.72924).abs() < 5e-5);
    // Line 2 asks for a ZVD shaper: the same JSON as `slew solve --kind zvd --json`.
    let complex_poles = config_dir().join("ex4_3_complex_poles.toml");
    let zvd = slew_json([
        OsStr::new("solve"),
        complex_poles.as_os_str(),
        OsStr::new("--kind"),
        OsStr::new("zvd"),
        OsStr::new("--json"),
    ]);
    assert_eq!(lines[1], zvd);
    assert!((lines[2]["arrival_time"].as_f64().unwrap() - 0.5).abs() < 1e-12);

    // A bad line answers with its error, in place, and the exit status is 2.
    let bad = dir.join("bad.jsonl");
    let unstable = "[system]\nnum = [1.0]\nden = [1.0, -1.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.5\n";
    std::fs::write(
        &bad,
        format!(
            "{}\n{{not json\n{}\n{}\n",
            good[2],
            serde_json::Value::String(unstable.into()),
            good[2]
        ),
    )
    .unwrap();
    let out = slew()
        .args(["solve", "--batch"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0]["arrival_time"].is_number());
    assert_eq!(lines[1]["error"]["kind"], "parse");
    assert_eq!(lines[1]["error"]["line"], 2);
    assert_eq!(lines[2]["error"]["kind"], "unstable");
    assert!(lines[3]["arrival_time"].is_number());
}
