//! `slew identify` end to end: the shipped demo recording identified, its problem file solved
//! by `slew solve`; bad input is exit 2 with the reason (JSON with --json).

use std::path::{Path, PathBuf};
use std::process::Command;

fn slew() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slew"))
}

fn recording() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/mace-demo-full.mcap")
}

#[test]
fn identify_writes_a_problem_that_solves_to_the_thesis_answer() {
    let dir = std::env::temp_dir().join(format!("slew-identify-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("el.toml");
    let template = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/mace_zeros.toml");
    let o = slew()
        .arg("identify")
        .arg(recording())
        .args([
            "--joint",
            "primary_gimbal_elevation",
            "--window",
            "0:33",
            "--json",
        ])
        .arg("--template")
        .arg(&template)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["modes"].as_array().unwrap().len(), 4, "{j}");
    assert_eq!(j["order_rule"], "bic");
    assert!(
        (j["modes"][0]["hz"].as_f64().unwrap() - 1.55).abs() < 1e-6,
        "{j}"
    );
    // the problem file: the identified system with the template's limits and move; the
    // time-optimal command of MACE with zeros, thesis ch. 7: t_n = 0.0638 s
    let o = slew()
        .arg("solve")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let t_n = s["arrival_time"].as_f64().unwrap();
    assert!((t_n - 0.0638).abs() < 5e-4, "t_n {t_n}");
    // recommend from the identification itself: its problem file, the band from its
    // standard errors (a noise-free recording: tiny, so the floors of 1 % and 10 %)
    let json = dir.join("el.json");
    std::fs::write(&json, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    let o = slew()
        .arg("recommend")
        .arg(&json)
        .args([
            "--kind",
            "time-optimal",
            "--kind",
            "zvd",
            "--samples",
            "10",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["band"]["frequency"].as_f64(), Some(0.01), "{r}");
    assert_eq!(r["band"]["damping"].as_f64(), Some(0.1), "{r}");
    assert_eq!(r["candidates"].as_array().unwrap().len(), 2, "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_exit_2_with_the_reason() {
    for (args, want) in [
        (vec!["--window", "40:43"], "constant"),
        (vec!["--joint", "tilt"], "the joint states name"),
        (vec!["--window", "3:1"], "expected 0 <= A < B"),
        (vec!["--modes", "0"], "at least 1"),
    ] {
        let o = slew()
            .arg("identify")
            .arg(recording())
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let o = slew()
        .args(["identify", "/nonexistent.mcap", "--json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["error"]["kind"], "input", "{j}");
}
