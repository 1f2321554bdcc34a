//! The analysis subcommands through `slew_design::cli::run`: outputs, files and exit codes.

use clap::Parser;
use slew_design::cli::{run, AnalysisCommand};
use std::path::Path;
use std::process::ExitCode;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: AnalysisCommand,
}

fn cmd(args: &[&str]) -> AnalysisCommand {
    let mut v = vec!["slew"];
    v.extend_from_slice(args);
    Cli::try_parse_from(v).unwrap().cmd
}

fn config(name: &str) -> String {
    format!("{}/../../config/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Runs `args --out OUT`, expects success and returns the SVG written to `out`.
fn run_to_svg(args: &[&str], out: &Path) -> String {
    let mut args = args.to_vec();
    args.extend(["--out", out.to_str().unwrap()]);
    assert_eq!(run(cmd(&args)), ExitCode::SUCCESS);
    std::fs::read_to_string(out).unwrap()
}

#[test]
fn bad_input_exits_2() {
    assert_eq!(
        run(cmd(&["compare", "/nonexistent/problem.toml"])),
        ExitCode::from(2)
    );
    assert_eq!(
        run(cmd(&["compare", "/nonexistent/problem.toml", "--json"])),
        ExitCode::from(2)
    );
    let sm = config("spring_mass.toml");
    assert_eq!(
        run(cmd(&["insensitivity", &sm, "--kind", "nonsense"])),
        ExitCode::from(2)
    );
    assert_eq!(
        run(cmd(&["insensitivity", &sm, "--from", "1.2"])),
        ExitCode::from(2)
    );
    assert_eq!(
        run(cmd(&["plot", &sm, "--kind", "step", "--out", "/tmp/x.svg"])),
        ExitCode::from(2)
    );
}

#[test]
fn insensitivity_and_plot_write_svg() {
    let dir = std::env::temp_dir().join(format!("slew-design-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sm = config("spring_mass.toml");
    let svg = run_to_svg(
        &[
            "insensitivity",
            &sm,
            "--kind",
            "time-optimal",
            "--kind",
            "no-tail",
            "--points",
            "21",
            "--json",
        ],
        &dir.join("curves.svg"),
    );
    assert!(
        svg.contains("<svg") && svg.contains("residual [% of move]") && svg.contains("no-tail")
    );
    let svg = run_to_svg(
        &["plot", &sm, "--kind", "time-optimal", "--kind", "pulse"],
        &dir.join("plot.svg"),
    );
    assert!(svg.contains("time [s]") && svg.contains("pulse"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_fuel_sweep_writes_its_curve_and_refuses_a_stable_plant() {
    let dir = std::env::temp_dir().join(format!("slew-fuel-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = run_to_svg(
        &[
            "compare",
            &config("spacecraft_fuel.toml"),
            "--fuel-sweep",
            "5",
        ],
        &dir.join("fuel.svg"),
    );
    assert!(svg.contains("<svg") && svg.contains("shortest move time"));
    // the MACE gimbal has no rigid-body pole: a budget cannot bind a command that holds dy/G(0)
    assert_eq!(
        run(cmd(&[
            "compare",
            &config("mace_3mode.toml"),
            "--fuel-sweep",
            "5"
        ])),
        ExitCode::from(2)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
