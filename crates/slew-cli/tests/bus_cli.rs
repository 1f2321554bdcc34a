//! The bus subcommands refuse a bad scenario file before any node starts: exit status 2 and
//! one line naming the file and the key. (Nothing here reaches DDS: every configuration is
//! refused at load.)

use std::path::{Path, PathBuf};
use std::process::Command;

fn mace() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/mace.toml");
    std::fs::read_to_string(p).unwrap()
}

fn write(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slew-bus-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_bad_scenario_is_exit_2_naming_the_key() {
    let cases = [
        (
            "zeta.toml",
            mace().replacen("zeta = 0.22", "zeta = -0.22", 1),
            "plant.truth.modes[1].zeta",
        ),
        (
            "rate.toml",
            mace().replacen("rate_hz = 500.0", "rate = 500.0", 1),
            "playback.rate",
        ),
        (
            "method.toml",
            mace().replacen("method = \"smooth\"", "method = \"warp\"", 1),
            "demo.commands[6].method",
        ),
    ];
    for (name, text, key) in cases {
        let path = write(name, &text);
        for sub in ["serve", "play", "plant", "record", "demo", "bench-bus"] {
            let out = Command::new(env!("CARGO_BIN_EXE_slew"))
                .args([sub, "--config"])
                .arg(&path)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{sub} {name}: {err}");
            let line = err
                .lines()
                .find(|l| l.starts_with("slew: "))
                .unwrap_or_default();
            assert!(line.contains(&format!("{name}: {key}")), "{sub}: {err}");
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_slew"))
        .args(["serve", "--config", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
