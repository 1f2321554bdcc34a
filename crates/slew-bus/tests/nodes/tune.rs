//! `slew tune` on the perturbed scenario (issue 11): the design model's command played on a
//! plant whose modes differ, the plant identified from that recording, the recommended command
//! of the identified model played, all in one MCAP that explains itself.
//!
//! Checked from the recording and the config, not from the tune's own figures: the identified
//! modes against the truth of `config/mace-perturbed.toml` (frequency within 1 %, damping
//! within 25 %, DC gain within 2 %); the residual of both moves by the one analysis of the
//! recording, the redesigned one at least 5x smaller; the redesigned command (as recorded on
//! `/slew/solutions`) simulated offline on the truth model with the 2 ms sampling under the
//! recommendation's tolerance; the identified model, problem file and recommendation in the
//! file's metadata and attachments, the problem file the one the redesign was solved from.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`.

use std::path::Path;
use std::process::Command;

use slew_bus::config::BusConfig;
use slew_bus::{command, demo, plant};
use slew_design::recommend::flexible;
use slew_recording::analysis::decode;
use slew_recording::read::Recording;

use crate::common;
use common::{out_dir, repo, slew_bin, QUIET_LOG};

const OUT: &str = "slew-tune-tests";

/// Run `slew tune --json` with `args`; its report.
fn tune(out: &Path, args: &[&str]) -> serde_json::Value {
    let o = Command::new(slew_bin())
        .args([
            "tune",
            "--config",
            "config/mace-perturbed.toml",
            "--json",
            "--out",
        ])
        .arg(out)
        .args(args)
        .current_dir(repo())
        .env("RUST_LOG", QUIET_LOG)
        .output()
        .expect("run slew tune");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "slew tune failed: {}\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Everything the module doc promises, for the tune's report `r` and recording `path`.
fn check(r: &serde_json::Value, path: &Path) {
    let cfg = BusConfig::load(&repo().join("config/mace-perturbed.toml")).unwrap();
    let joint = cfg.joints.driven_index().unwrap();
    let truth = cfg.truth_model_for(joint).unwrap();

    // the identified modes against the truth
    let id = &r["identified"];
    let modes = id["modes"].as_array().unwrap();
    let true_modes = flexible(&truth);
    assert_eq!(modes.len(), true_modes.len(), "{id}");
    for &(w, z) in &true_modes {
        let hz = w / std::f64::consts::TAU;
        let m = modes
            .iter()
            .min_by(|a, b| {
                (f(&a["hz"]) - hz)
                    .abs()
                    .total_cmp(&(f(&b["hz"]) - hz).abs())
            })
            .unwrap();
        let (fe, ze) = (f(&m["hz"]) / hz - 1.0, f(&m["zeta"]) / z - 1.0);
        println!(
            "truth {hz:.4} Hz zeta {z:.4}: identified {m}, errors {:+.4} % / {:+.3} %",
            fe * 100.0,
            ze * 100.0
        );
        assert!(fe.abs() < 0.01, "frequency of the {hz} Hz mode off by {fe}");
        assert!(ze.abs() < 0.25, "damping of the {hz} Hz mode off by {ze}");
    }
    let dc = f(&id["dc_gain"]);
    assert!((dc / truth.dc_gain() - 1.0).abs() < 0.02, "DC gain {dc}");

    // both moves from the recording, by the one analysis
    let a = demo::analyze_recording(path, &cfg).unwrap();
    let residual = |which: &str| {
        let cid = r[which]["command_id"].as_str().unwrap();
        let m = a
            .finished_move(cid)
            .unwrap_or_else(|| panic!("no finished move {cid} ({which}) in the recording"));
        assert_eq!(m.state.as_deref(), Some("done"));
        assert_eq!(m.stream.setpoints_lost, Some(0), "{which}");
        m.response.peak_residual.unwrap()
    };
    let (before, after) = (residual("before"), residual("after"));
    println!(
        "residual before {:.4} mdeg ({}), after {:.4} mdeg ({}): {:.1} x",
        before.to_degrees() * 1e3,
        r["before"]["kind"],
        after.to_degrees() * 1e3,
        r["after"]["kind"],
        before / after
    );
    assert!(
        before >= 5.0 * after,
        "before {before} rad, after {after} rad"
    );
    assert_eq!(f(&r["before"]["residual"]), before);
    assert_eq!(f(&r["after"]["residual"]), after);

    // the redesigned command, as recorded, simulated on the truth with the 2 ms sampling
    let rec = Recording::read(path).unwrap();
    let d = decode(&rec, &demo::analyze_options(&cfg).unwrap());
    let after_id = r["after"]["command_id"].as_str().unwrap();
    let sol = d
        .solution_for(after_id, Some(joint))
        .expect("the redesigned command on /slew/solutions");
    let profile = command::from_msg(sol).unwrap();
    let sim = plant::sampling_residual(
        &truth.realize(),
        truth.dc_gain(),
        &profile,
        sol.final_value,
        1.0 / cfg.playback.rate_hz,
        cfg.playback.sampling,
        cfg.demo.settle_s,
    );
    let tol = f(&r["recommendation"]["tolerance_percent"]);
    let pct = sim / cfg.problem.motion.dy.abs() * 100.0;
    println!("the redesigned command on the truth (offline, sampled): {pct:.4} % of the move, tolerance {tol} %");
    assert!(pct < tol, "{pct} % >= {tol} %");
    let rec_kind = r["recommendation"]["recommended"].as_str().unwrap();
    assert_eq!(r["after"]["kind"].as_str(), Some(rec_kind));

    // the file explains itself
    let meta = rec
        .metadata
        .iter()
        .find(|m| m.name == "slew.tune")
        .expect("metadata slew.tune");
    assert_eq!(meta.metadata["after_kind"], rec_kind);
    let att = |name: &str| {
        rec.attachments
            .iter()
            .find(|a| a.name == name)
            .unwrap_or_else(|| panic!("no attachment {name}"))
            .data
            .clone()
    };
    let toml_text = String::from_utf8(att("slew/identified_problem.toml")).unwrap();
    assert_eq!(Some(toml_text.as_str()), id["problem_toml"].as_str());
    slew_solver::Problem::from_toml_str(&toml_text).expect("the problem file parses");
    let idj: serde_json::Value = serde_json::from_slice(&att("slew/identified.json")).unwrap();
    assert_eq!(&idj, id);
    let recj: serde_json::Value = serde_json::from_slice(&att("slew/recommendation.json")).unwrap();
    assert_eq!(recj["recommended"].as_str(), Some(rec_kind));
    assert!(rec.integrity.is_intact());
}

#[test]
#[ignore = "needs a private network namespace (tests/bus/run.sh)"]
fn tune_identifies_the_perturbed_plant_and_its_redesign_leaves_a_fifth_of_the_residual() {
    let dir = out_dir(OUT);
    let out = dir.join("tune.mcap");
    let r = tune(&out, &[]);
    // a good first fit: no excitation played
    assert!(r["excitation"].is_null(), "{}", r["excitation_reason"]);
    check(&r, &out);
}

#[test]
#[ignore = "needs a private network namespace (tests/bus/run.sh)"]
fn tune_with_the_excitation_identifies_from_both_moves() {
    let dir = out_dir(OUT);
    let out = dir.join("tune-excite.mcap");
    let r = tune(&out, &["--excite", "always", "--hold", "3", "--rest", "4"]);
    assert_eq!(
        r["excitation"]["kind"].as_str(),
        Some("excite:chirp:0:0:8:0.5")
    );
    // the window runs from the first move to the end of the excitation's hold
    let w = r["identified"]["window_s"].as_array().unwrap();
    assert!(f(&w[1]) - f(&w[0]) > 3.0 + 3.0, "{w:?}");
    // the first fit is reported beside the one over both moves
    assert_eq!(r["fit_ratios"].as_array().unwrap().len(), 2);
    check(&r, &out);
}
