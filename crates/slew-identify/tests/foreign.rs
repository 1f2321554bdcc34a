//! Identification on recordings other tools wrote (issue 11): a two-mode plant's response
//! (1.2 Hz zeta 0.03, 4.5 Hz zeta 0.1, DC gain 1.5, 2e-6 noise) written by the Python `mcap`
//! writer (mcap-ros2-support, setpoints stamped with their ticks) and by `rosbags` (a rosbag2
//! directory; publish time = log time, so the setpoints carry their receive times), made by
//! `tests/fixtures/foreign_plant.py` with the project's venv. `#[ignore]`d: tests/run.sh
//! creates the venv and runs it with `--ignored`, where a missing venv is a failure.

use std::path::{Path, PathBuf};

#[path = "../../slew-recording/tests/fixtures/venv.rs"]
mod venv;

use slew_identify::{identify, DataOptions, FitOptions, ProblemBase};
use slew_recording::read::Recording;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("slew-identify-foreign-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
#[ignore = "needs the project's .venv (Python mcap writer, rosbags): tests/run.sh creates it and runs this with --ignored"]
fn a_plant_recorded_by_python_mcap_and_by_rosbags_is_identified() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/foreign_plant.py");
    let (a, bag) = (tmp("plant-python.mcap"), tmp("plant-rosbags"));
    venv::write_foreign(&script, &a, &bag);
    for (path, stamped) in [(a.as_path(), true), (bag.as_path(), false)] {
        let rec = Recording::read(path).unwrap();
        assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
        let s = slew_identify::from_recording(&rec, &DataOptions::default()).unwrap();
        assert_eq!(s.joint_name.as_deref(), Some("axis"));
        let id = identify(&s, &FitOptions::default(), &ProblemBase::FromData).unwrap();
        eprintln!("{}:\n{}", path.display(), id.to_text());
        assert_eq!(id.modes.len(), 2, "{}: the order by BIC", path.display());
        for (m, (hz, zeta)) in id.modes.iter().zip([(1.2, 0.03), (4.5, 0.1)]) {
            assert!((m.hz / hz - 1.0).abs() < 0.01, "{}: {m:?}", path.display());
            assert!(
                (m.zeta / zeta - 1.0).abs() < 0.25,
                "{}: {m:?}",
                path.display()
            );
        }
        assert!((id.dc_gain / 1.5 - 1.0).abs() < 0.02, "DC {}", id.dc_gain);
        assert!(
            (0.7..1.3).contains(&(id.residual_rms / 2e-6)),
            "{}: residual {}",
            path.display(),
            id.residual_rms
        );
        // setpoints with their ticks pair as stamped; with receive times they pair late and
        // the fit finds the shift
        if stamped {
            assert_eq!(id.input_shift, 0);
        } else {
            assert_ne!(id.input_shift, 0);
        }
    }
}
