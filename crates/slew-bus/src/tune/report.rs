//! What a tune did and found ([`TuneReport`]): written into its recording and as text
//! ([`format_report`]).

use std::path::PathBuf;

use serde::Serialize;

use slew_design::recommend::{Band, Recommendation};
use slew_identify::Identified;
use slew_recording::read::AttachmentRec;

/// One played move, from the recording.
#[derive(Clone, Debug, Serialize)]
pub struct Played {
    pub label: String,
    pub kind: String,
    pub command_id: String,
    /// The model the command was designed on (`design` or `identified`).
    pub model: &'static str,
    /// t_n of the command (s).
    pub move_time_s: f64,
    /// max |y - target| after t_n (rad), from the recording.
    pub residual: Option<f64>,
    /// From t = 0 until |y - target| stays within 2 % of the move (s).
    pub settling_time_2pct_s: Option<f64>,
}

/// One identified mode beside the truth mode nearest in frequency.
#[derive(Clone, Debug, Serialize)]
pub struct ModeCheck {
    pub hz: f64,
    pub hz_se: Option<f64>,
    pub zeta: f64,
    pub zeta_se: Option<f64>,
    pub truth_hz: Option<f64>,
    pub truth_zeta: Option<f64>,
}

/// What a tune did and found.
#[derive(Debug, Serialize)]
pub struct TuneReport {
    pub recording: PathBuf,
    pub joint: String,
    pub before: Played,
    pub excitation: Option<Played>,
    pub after: Played,
    /// Why the excitation was played (or not).
    pub excitation_reason: String,
    /// The identification the redesign used, and the fit ratio (residual / noise) of each.
    pub identified: Identified,
    pub fit_ratios: Vec<f64>,
    pub modes: Vec<ModeCheck>,
    pub band: Band,
    /// Where the band comes from.
    pub band_reason: String,
    pub recommendation: Recommendation,
    /// before residual / after residual.
    pub improvement: Option<f64>,
    /// The SVG drawn beside the recording, or why not.
    pub plot: Result<PathBuf, String>,
}

/// Write the tune's findings into its recording (the [`tune`](super) module doc).
pub(super) fn annotate(r: &TuneReport, problem_toml: &str) -> Result<(), String> {
    let mdeg =
        |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.4}", v.to_degrees() * 1e3));
    let meta = mcap::records::Metadata {
        name: "slew.tune".into(),
        metadata: [
            ("joint", r.joint.clone()),
            ("before_kind", r.before.kind.clone()),
            ("before_residual_mdeg", mdeg(r.before.residual)),
            ("after_kind", r.after.kind.clone()),
            ("after_residual_mdeg", mdeg(r.after.residual)),
            ("excitation", r.excitation_reason.clone()),
            ("recommendation_rule", r.recommendation.rule.clone()),
            (
                "identified_modes_hz",
                r.identified
                    .modes
                    .iter()
                    .map(|m| format!("{:.4}", m.hz))
                    .collect::<Vec<_>>()
                    .join(","),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
    };
    let now = crate::rt::system_now_ns();
    let att = |name: &str, media: &str, data: Vec<u8>| AttachmentRec {
        name: name.into(),
        media_type: media.into(),
        log_time: now,
        create_time: now,
        data,
    };
    let attachments = vec![
        att(
            "slew/identified.json",
            "application/json",
            json_bytes(&r.identified),
        ),
        att(
            "slew/identified_problem.toml",
            "application/toml",
            problem_toml.as_bytes().to_vec(),
        ),
        att(
            "slew/recommendation.json",
            "application/json",
            json_bytes(&r.recommendation),
        ),
    ];
    slew_recording::recover::annotate(&r.recording, vec![meta], attachments)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn json_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec_pretty(v).unwrap_or_default()
}

/// The tune's report as text: the identified vs true modes, the recommendation's rule, the
/// before / after table (angles in millidegrees).
pub fn format_report(r: &TuneReport) -> String {
    let mdeg = |x: Option<f64>| x.map_or(f64::NAN, |v| v.to_degrees() * 1e3);
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    let mut s = format!(
        "slew tune, joint {}: identified from the recording ({} samples, {:.1} to {:.1} s; excitation {})\n",
        r.joint, r.identified.samples, r.identified.window_s.0, r.identified.window_s.1, r.excitation_reason
    );
    s += &format!(
        "fit: residual {:.3} urad rms = {:.2} x the noise estimate ({:.3} urad), variance explained {:.6}, DC gain {:.5}\n",
        r.identified.residual_rms * 1e6,
        r.fit_ratios.last().copied().unwrap_or(f64::NAN),
        r.identified.noise_rms_estimate * 1e6,
        r.identified.variance_explained,
        r.identified.dc_gain
    );
    s += "mode   identified [Hz]        zeta                  truth [Hz]  zeta    error f / zeta\n";
    for (i, m) in r.modes.iter().enumerate() {
        let err = |a: f64, b: Option<f64>| {
            b.map_or("-".into(), |b| format!("{:+.3} %", (a / b - 1.0) * 100.0))
        };
        s += &format!(
            "{:>4}   {:>8.4} +- {:<9} {:>7.4} +- {:<9} {:>10} {:>7}   {} / {}\n",
            i + 1,
            m.hz,
            opt(m.hz_se, 4),
            m.zeta,
            opt(m.zeta_se, 4),
            opt(m.truth_hz, 4),
            opt(m.truth_zeta, 4),
            err(m.hz, m.truth_hz),
            err(m.zeta, m.truth_zeta)
        );
    }
    s += &format!(
        "recommend over +-{:.1} % frequency, +-{:.1} % damping ({}): {}\n",
        r.band.frequency * 100.0,
        r.band.damping * 100.0,
        r.band_reason,
        r.recommendation.rule
    );
    s += &format!(
        "{:12} {:18} {:11} {:>9} {:>14} {:>10}\n",
        "move", "kind", "model", "t_n [s]", "resid [mdeg]", "settle [s]"
    );
    for p in [Some(&r.before), r.excitation.as_ref(), Some(&r.after)]
        .into_iter()
        .flatten()
    {
        s += &format!(
            "{:12} {:18} {:11} {:>9.4} {:>14.4} {:>10}\n",
            p.label,
            p.kind,
            p.model,
            p.move_time_s,
            mdeg(p.residual),
            opt(p.settling_time_2pct_s, 3)
        );
    }
    s += &format!(
        "residual before / after: {}\n",
        r.improvement
            .map_or("-".to_string(), |x| format!("{x:.1} x"))
    );
    s += "resid: max |y - target| on /joint_states from t_n + 2 ms, from the recording; settle: until within 2 % of the move.\n";
    s += &format!(
        "recording: {} (metadata slew.tune; attachments slew/identified.json, slew/identified_problem.toml, slew/recommendation.json)\n",
        r.recording.display()
    );
    match &r.plot {
        Ok(p) => s += &format!("plot:      {}\n", p.display()),
        Err(e) => s += &format!("plot:      not drawn: {e}\n"),
    }
    s
}
