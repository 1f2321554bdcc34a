//! What follows from a fit: the band of its modes, widened when the fit is poor, and when the
//! excitation is played.

use super::*;
use slew_design::recommend::Band;
use slew_identify::{Identified, IdentifiedMode};

fn identified(modes: Vec<IdentifiedMode>, residual: f64, noise: f64) -> Identified {
    Identified {
        joint: 0,
        joint_name: None,
        samples: 1000,
        period_s: 0.002,
        window_s: (0.0, 2.0),
        method: slew_identify::report::METHOD,
        order_rule: "bic",
        trials: vec![],
        structure: slew_identify::model::Structure::ModalSum,
        modes,
        dc_gain: 1.0,
        dc_gain_se: None,
        zeros: vec![],
        feedthrough_delay: 0,
        input_shift: 0,
        residual_rms: residual,
        noise_rms_estimate: noise,
        variance_explained: 0.99,
        problem_toml: None,
        notes: vec![],
    }
}

fn mode(hz: f64, hz_se: Option<f64>, zeta: f64, zeta_se: Option<f64>) -> IdentifiedMode {
    IdentifiedMode {
        hz,
        hz_se,
        zeta,
        zeta_se,
    }
}

#[test]
fn the_band_is_that_of_the_identified_modes() {
    let id = identified(vec![mode(2.0, Some(0.04), 0.2, Some(0.001))], 1.0, 1.0);
    assert_eq!(
        band_of(&id),
        Band::from_estimates(&[(2.0, Some(0.04), 0.2, Some(0.001))])
    );
    assert!((band_of(&id).frequency - 0.06).abs() < 1e-12);
}

#[test]
fn a_poor_fit_widens_the_band() {
    let m = vec![mode(2.0, Some(1e-6), 0.2, Some(1e-6))];
    let (b, why) = band_for(&identified(m.clone(), 1.0e-6, 1.0e-6));
    assert_eq!(
        b,
        Band::from_estimates(&[(2.0, Some(1e-6), 0.2, Some(1e-6))])
    );
    assert!(why.contains("standard errors"), "{why}");
    let (b, why) = band_for(&identified(m, 4.0e-6, 1.0e-6));
    assert_eq!(b, POOR_FIT_BAND);
    assert!(why.contains("4.00 x the noise"), "{why}");
}

#[test]
fn the_excitation_is_played_when_the_fit_is_poor_or_failed_or_asked_for() {
    let good = Ok(identified(vec![], 1.2e-6, 1.0e-6));
    let poor = Ok(identified(vec![], 1.6e-6, 1.0e-6));
    let failed: Result<Identified, String> = Err("too short".into());
    assert!(!excitation_needed(&good, Excite::Auto).0);
    assert!(excitation_needed(&poor, Excite::Auto).0);
    let (yes, why) = excitation_needed(&failed, Excite::Auto);
    assert!(yes && why.contains("too short"), "{why}");
    assert!(excitation_needed(&good, Excite::Always).0);
    assert!(!excitation_needed(&poor, Excite::Never).0);
    assert!(excitation_needed(&poor, Excite::Auto)
        .1
        .contains("1.60 x the noise"));
}
