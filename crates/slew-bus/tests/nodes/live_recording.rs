//! The live-shaped segment of the shipped demo recording (`recordings/mace-demo-full.mcap`,
//! made by `slew demo` with `config/mace.toml`), explained offline (no DDS): every recorded
//! setpoint array of the segment is the `[shape]` shapers' output for the recorded targets,
//! bit for bit, and the figures the demo prints for it follow from the recording.

use slew_bus::config::BusConfig;
use slew_bus::demo;

use crate::common;
use common::{config_path, repo};

#[test]
fn the_shipped_live_segment_is_the_shapers_output_for_its_targets() {
    let cfg = BusConfig::load(&config_path()).unwrap();
    let path = repo().join("recordings/mace-demo-full.mcap");
    let driven = demo::analyze_recording(&path, &cfg).unwrap();
    let segs = demo::live::explain(&path, &cfg, &driven).unwrap();
    assert_eq!(segs.len(), 1, "one live-shaped segment");
    let s = &segs[0];
    assert_eq!(s.explained, Ok(()));
    // the demo's joystick: 3 s of targets 4-40 ms apart and a burst of 10 within a tick
    assert!(s.targets > 80 && s.landed < s.targets, "{s:?}");
    assert!(s.landed > 50, "{s:?}");
    // 3 s of targets, the shaper's delay and the hold after it, on the 500 Hz grid
    assert!(s.ticks > 2500, "{s:?}");
    // the elevation is ZVD-shaped for the modes of the plant (truth = design in this
    // scenario): its recorded stream leaves a residual of the sampling only, the same targets
    // unshaped leave more than a hundred times as much; the azimuth passes through unshaped
    let mdeg = |x: f64| x.to_degrees() * 1e3;
    assert!(mdeg(s.sim[0]) < 0.01, "{s:?}");
    assert!(s.unshaped[0] > 100.0 * s.sim[0], "{s:?}");
    assert_eq!(
        s.unshaped[1], s.sim[1],
        "the pass-through joint is its own unshaped stream"
    );
    assert!(mdeg(s.sim[1]) > 1.0, "{s:?}");
    // a segment explained against targets that were not the recorded ones fails, naming a tick
    let targets_free = tempfile_without_targets(&path);
    let broken = demo::live::explain(&targets_free, &cfg, &driven).unwrap();
    assert!(broken[0].explained.is_err(), "{:?}", broken[0]);
    let _ = std::fs::remove_file(&targets_free);
}

/// A copy of the recording without its `/gimbal/targets` messages.
fn tempfile_without_targets(path: &std::path::Path) -> std::path::PathBuf {
    let out =
        std::env::temp_dir().join(format!("slew-live-no-targets-{}.mcap", std::process::id()));
    let bytes = std::fs::read(path).unwrap();
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&out).unwrap(),
    ))
    .unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/gimbal/targets" {
            w.write(&m).unwrap();
        }
    }
    w.finish().unwrap();
    out
}
