//! Recordings written by other tools: the Python `mcap` writer (mcap-ros2-support) and
//! `rosbags` (a rosbag2 directory with MCAP storage), made by `tests/fixtures/foreign.py` with
//! the project's venv (`<workspace>/.venv`). `#[ignore]`d: tests/run.sh creates the venv and then
//! runs it with `--ignored`, where a missing venv is a failure.

mod common;
#[path = "fixtures/venv.rs"]
mod venv;

use std::path::Path;
use std::process::Command;

use slew_recording::analysis::{analyze, AnalyzeOptions};
use slew_recording::read::Recording;

#[test]
#[ignore = "needs the project's .venv (Python mcap writer, rosbags): tests/run.sh creates it and runs this with --ignored"]
fn files_from_python_mcap_and_rosbags_read_analyse_and_replay() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/foreign.py");
    let a = common::tmp("foreign-mcap-python.mcap");
    let bag = common::tmp("foreign-rosbags");
    venv::write_foreign(&script, &a, &bag);
    let tau: f64 = 0.05;
    for (path, has_publish_time) in [(a.as_path(), true), (bag.as_path(), false)] {
        let rec = Recording::read(path).unwrap();
        assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
        assert_eq!(rec.profile, "ros2");
        assert_eq!(rec.messages.len(), 3000);
        let i = slew_recording::info::info(&rec, "foreign", "/slew/solutions");
        assert_eq!(i.channels.len(), 2);
        assert!(i.commands.is_empty());
        let an = analyze(&rec, "foreign", &AnalyzeOptions::default());
        assert!(an.decode_errors.is_empty(), "{:?}", an.decode_errors);
        assert_eq!(an.moves.len(), 2, "{}", an.to_text());
        for (m, dy) in an.moves.iter().zip([0.5, -0.75]) {
            assert_eq!(m.source, "setpoints");
            assert!((m.response.move_size.unwrap() - dy).abs() < 1e-12);
            // first-order lag with a one-tick delay: rise tau ln 9, 2 % settling tau ln 50 + dt
            assert!((m.response.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 0.002);
            assert!((m.response.settling_time_2pct_s.unwrap() - tau * 50f64.ln()).abs() < 0.004);
            assert!(m.response.overshoot_pct.unwrap() < 1e-9);
        }
        let lat = an.topics[0].latency_us.p50.unwrap();
        if has_publish_time {
            assert!(lat > 100.0, "{lat}");
        } else {
            // rosbags writes publish_time = log_time
            assert_eq!(lat, 0.0);
        }
        // replays (rehearsal at 50x)
        let r = slew_recording::replay::replay_to_file(
            &rec,
            &[],
            &slew_recording::pacing::Pacing {
                rate: 50.0,
                ..Default::default()
            },
            None,
        )
        .unwrap();
        assert_eq!(r.messages, 3000);
    }

    // and a file recovered from a truncated one is accepted by both foreign readers
    let full = common::tmp("foreign-full.mcap");
    common::write_known(&full, &common::Layout::default());
    let bytes = std::fs::read(&full).unwrap();
    let cut = common::tmp("foreign-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let fixed = common::tmp("foreign-recovered.mcap");
    let r = slew_recording::recover(&cut, &fixed).unwrap();
    let check = "import sys\nfrom mcap.reader import make_reader\nfrom pathlib import Path\nfrom rosbags.highlevel import AnyReader\nr = make_reader(open(sys.argv[1], 'rb'))\nn = r.get_summary().statistics.message_count\nwith AnyReader([Path(sys.argv[1])]) as ar:\n    assert ar.message_count == n\nprint(n)\n";
    let out = Command::new(venv::python())
        .arg("-c")
        .arg(check)
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let n: u64 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
    assert_eq!(n, r.messages_written);
}
