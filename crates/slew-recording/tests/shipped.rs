//! The sample recordings in `recordings/` (made by the real `slew demo`; see its README).

use std::path::{Path, PathBuf};

use slew_recording::analysis::{analyze, AnalyzeOptions};
use slew_recording::read::Recording;

/// A committed sample recording (its absence is a failure, not a skip).
fn sample(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../recordings")
        .join(name);
    assert!(p.exists(), "{} is missing", p.display());
    p
}

#[test]
fn the_demo_recording_analyses_like_the_demo_table() {
    let p = sample("mace-demo.mcap");
    let rec = Recording::read(&p).unwrap();
    assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
    assert_eq!(rec.messages.len(), 17625);
    let a = analyze(&rec, "demo", &AnalyzeOptions::default());
    let kinds: Vec<_> = a.moves.iter().map(|m| m.kind.as_deref()).collect();
    assert_eq!(
        kinds,
        [
            Some("time_optimal"),
            Some("time_optimal"),
            Some("time_optimal"),
            Some("step")
        ]
    );
    let m0 = &a.moves[0];
    let one_deg = 1f64.to_radians();
    assert!((m0.response.move_size.unwrap() - one_deg).abs() < 1e-6);
    // the demo table: 0.1512 mdeg residual after t_n on the plant = design model
    assert!(m0.response.peak_residual.unwrap().to_degrees() * 1e3 < 0.2);
    assert!(
        (m0.response.command_end_s.unwrap() - m0.response.arrival_time_s.unwrap()).abs() <= 0.002
    );
    assert!(a.moves.iter().all(|m| m.stream.setpoints_lost == Some(0)));
    assert!(a.moves[3].response.overshoot_pct.unwrap() > 10.0);
}

#[test]
fn the_killed_recording_is_read_and_recovered() {
    let p = sample("mace-demo-killed.mcap");
    let rec = Recording::read(&p).unwrap();
    let g = &rec.integrity;
    assert!(!g.finished && g.truncated_at.is_some());
    assert_eq!(g.lost_chunks.len(), 1);
    assert_eq!(rec.messages.len(), 8861);
    let a = analyze(&rec, "killed", &AnalyzeOptions::default());
    assert_eq!(a.moves.len(), 2);
    assert_eq!(a.moves[1].state.as_deref(), Some("playing"));
    let out =
        std::env::temp_dir().join(format!("slew-recording-killed-{}.mcap", std::process::id()));
    let r = slew_recording::recover(&p, &out).unwrap();
    assert_eq!(r.messages_written, 8861);
    let bytes = std::fs::read(&out).unwrap();
    let s = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(s.stats.unwrap().message_count, 8861);
    let _ = std::fs::remove_file(&out);
}

/// The current demo (`config/mace.toml`): seven plays, the second of both gimbal axes
/// (`sync = "arrival"`), then a live-shaped segment no Play sent.
#[test]
fn the_full_demo_recording_has_both_axes_every_kind_and_a_live_segment() {
    let p = sample("mace-demo-full.mcap");
    let rec = Recording::read(&p).unwrap();
    assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
    assert_eq!(rec.messages.len(), 39121);
    let joint = |j: usize| {
        analyze(
            &rec,
            "full",
            &AnalyzeOptions {
                joint: Some(j),
                ..Default::default()
            },
        )
    };
    let (el, az) = (joint(0), joint(1));
    let kinds: Vec<_> = el.moves.iter().map(|m| m.kind.as_deref()).collect();
    assert_eq!(
        kinds,
        [
            Some("time-optimal"),
            Some("time-optimal"),
            Some("time-optimal"),
            Some("time-optimal"),
            Some("zvd-conv"),
            Some("ei"),
            Some("smooth"),
            None
        ]
    );
    let sources: Vec<_> = el.moves.iter().map(|m| m.source.as_str()).collect();
    assert_eq!(sources[..7], ["status"; 7]);
    assert_eq!(sources[7], "setpoints");
    // the two-axis move: named by the demo, each joint's command found through the recorded
    // Play; the azimuth moves -0.5 deg and arrives with the elevation (to 1 ns, the search's
    // tolerance)
    let (e, a) = (&el.moves[1], &az.moves[1]);
    assert!(e.command_id.as_deref().unwrap().starts_with("demo-"));
    assert_eq!(a.kind.as_deref(), Some("time-optimal"));
    let (te, ta) = (
        e.response.arrival_time_s.unwrap(),
        a.response.arrival_time_s.unwrap(),
    );
    assert!((te - ta).abs() < 1e-9, "arrivals {te} vs {ta}");
    assert!((a.response.move_size.unwrap() + 0.5f64.to_radians()).abs() < 1e-9);
    assert!((e.response.move_size.unwrap() - 1f64.to_radians()).abs() < 1e-9);
    // a one-joint play analysed on the joint it did not move has no command there
    assert_eq!(az.moves[0].kind, None);
    assert_eq!(az.moves[0].response.move_size, Some(0.0));
    assert!(el
        .moves
        .iter()
        .chain(&az.moves)
        .filter(|m| m.source == "status")
        .all(|m| m.stream.setpoints_lost == Some(0)));
}
