//! How good an identification is and what follows from it: the fit ratio ([`fit_ratio`]),
//! whether to play the excitation ([`excitation_needed`]) and the band the recommendation
//! covers ([`band_for`]).

use super::Excite;
use slew_design::recommend::{Band, MIN_DAMPING_BAND, MIN_FREQUENCY_BAND, SIGMAS};
use slew_identify::Identified;

/// A fit whose residual RMS exceeds this many times the noise estimate is poor.
pub const POOR_FIT_RATIO: f64 = 1.5;
/// The least band recommended over when even the last fit is poor (it leaves dynamics out,
/// so its standard errors, which count only the noise, say too little).
pub const POOR_FIT_BAND: Band = Band {
    frequency: 0.05,
    damping: 0.2,
};

/// Residual RMS / the noise estimated from the data alone: near 1 the fit leaves nothing but
/// noise.
pub fn fit_ratio(id: &Identified) -> f64 {
    id.residual_rms / id.noise_rms_estimate.max(f64::MIN_POSITIVE)
}

/// Whether to play the excitation after the first identification, and why (the [`tune`](super)
/// module doc).
pub fn excitation_needed(first: &Result<Identified, String>, excite: Excite) -> (bool, String) {
    match (first, excite) {
        (_, Excite::Never) => (false, "not played (--excite never)".to_string()),
        (_, Excite::Always) => (true, "played (--excite always)".to_string()),
        (Ok(id), Excite::Auto) => {
            let r = fit_ratio(id);
            if r > POOR_FIT_RATIO {
                (true, format!("played: the first fit's residual is {r:.2} x the noise (> {POOR_FIT_RATIO})"))
            } else {
                (false, format!("not needed: the first fit's residual is {r:.2} x the noise (<= {POOR_FIT_RATIO})"))
            }
        }
        (Err(e), Excite::Auto) => (
            true,
            format!("played: the first move could not be identified ({e})"),
        ),
    }
}

/// The band the recommendation covers for identification `id`
/// ([`Band::from_estimates`]).
pub fn band_of(id: &Identified) -> Band {
    let est: Vec<_> = id
        .modes
        .iter()
        .map(|m| (m.hz, m.hz_se, m.zeta, m.zeta_se))
        .collect();
    Band::from_estimates(&est)
}

/// The band recommended over for `id`, and why: [`band_of`], widened to at least
/// [`POOR_FIT_BAND`] when the fit is poor.
pub fn band_for(id: &Identified) -> (Band, String) {
    let b = band_of(id);
    let r = fit_ratio(id);
    if r <= POOR_FIT_RATIO {
        return (
            b,
            format!(
                "{SIGMAS} standard errors of the least certain mode, at least {:.0} % / {:.0} %",
                MIN_FREQUENCY_BAND * 100.0,
                MIN_DAMPING_BAND * 100.0
            ),
        );
    }
    let w = Band {
        frequency: b.frequency.max(POOR_FIT_BAND.frequency),
        damping: b.damping.max(POOR_FIT_BAND.damping),
    };
    (
        w,
        format!(
            "the fit leaves {r:.2} x the noise (dynamics the model does not hold; its standard errors count only the noise): at least +-{:.0} % / +-{:.0} %",
            POOR_FIT_BAND.frequency * 100.0,
            POOR_FIT_BAND.damping * 100.0
        ),
    )
}
