//! `slew recommend`: which command kind to use when the plant is known only to within a band.
//!
//! For every kind: its move time, peak command, residual at the nominal model and the worst
//! residual over the band (each flexible mode's natural frequency within `±frequency` and
//! damping ratio within `±damping`, relative). The worst is the largest peak residual
//! (`max_{t >= t_end} |y - dy|`, % of the move, from the closed form of appendix A,
//! [`crate::insensitivity::residual_percent`]) over
//! - every mode alone at the corners and edge midpoints of its band (frequency at `1 ± f`
//!   with damping at `1 - d`, `1`, `1 + d`, and damping alone at `1 ± d`), and
//! - every corner of the whole box (each mode's frequency and damping at `1 ± f`, `1 ± d`,
//!   all combinations: `4^n` sets, when at most 1024), and
//! - a seeded Monte-Carlo draw of all modes at once (each mode's two factors uniform in its
//!   band): thesis Figs. 5.3-5.12 vary one parameter at a time, real plants vary all.
//!
//! It is the worst *found*: a finite search of the band, not a bound (the corners are where
//! it usually lies; `tests/recommend.rs` checks the pick by exact simulation at fresh draws).
//!
//! Zeros, real and rigid-body poles and the DC gain stay nominal. **The rule**: the fastest
//! kind (shortest move time) whose worst residual is at most the tolerance; if none is, none
//! is recommended and the kind with the smallest worst residual is named.

use serde::Serialize;
use slew_model::{Complex64, Model, Root};
use slew_solver::Problem;

use crate::insensitivity::residual_percent;
use crate::{design, AnalysisError, CommandKind, Designed};

/// The relative uncertainty of every flexible mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Band {
    /// of the natural frequency (0.1 = ±10 %)
    pub frequency: f64,
    /// of the damping ratio
    pub damping: f64,
}

/// A band from an identification (`slew identify`'s modes with their standard errors):
/// [`SIGMAS`] standard errors of the least certain mode, relative, at least
/// [`MIN_FREQUENCY_BAND`] in frequency and [`MIN_DAMPING_BAND`] in damping (the standard errors
/// count only the measurement noise, not what a reduced model leaves out), at most 90 %; a
/// mode without a standard error (a singular fit) gives the widest band.
pub const SIGMAS: f64 = 3.0;
/// The least frequency band [`Band::from_estimates`] gives.
pub const MIN_FREQUENCY_BAND: f64 = 0.01;
/// The least damping band [`Band::from_estimates`] gives.
pub const MIN_DAMPING_BAND: f64 = 0.1;

/// One identified mode: `(hz, hz_se, zeta, zeta_se)`.
pub type Estimate = (f64, Option<f64>, f64, Option<f64>);

impl Band {
    /// The band an identification leaves open ([`SIGMAS`]).
    pub fn from_estimates(modes: &[Estimate]) -> Band {
        let rel = |v: f64, se: Option<f64>| se.map_or(f64::INFINITY, |s| SIGMAS * s / v.abs());
        let worst = |f: &dyn Fn(&Estimate) -> f64, floor: f64| {
            modes.iter().map(f).fold(floor, f64::max).min(0.9)
        };
        Band {
            frequency: worst(&|m| rel(m.0, m.1), MIN_FREQUENCY_BAND),
            damping: worst(&|m| rel(m.2, m.3), MIN_DAMPING_BAND),
        }
    }

    /// The band of `slew identify --json`'s output `v` (its `modes`), or what is missing.
    pub fn from_identify_json(v: &serde_json::Value) -> Result<Band, String> {
        let modes = v["modes"]
            .as_array()
            .ok_or("no \"modes\" array (expected the output of slew identify --json)")?;
        let est = modes
            .iter()
            .map(|m| {
                let num = |k: &str| m[k].as_f64();
                match (num("hz"), num("zeta")) {
                    (Some(hz), Some(z)) => Ok((hz, num("hz_se"), z, num("zeta_se"))),
                    _ => Err(format!("mode {m}: expected hz and zeta numbers")),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Band::from_estimates(&est))
    }
}

/// One kind's figures.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub kind: String,
    pub move_time: f64,
    pub peak_command: f64,
    pub nominal_residual_percent: f64,
    pub worst_residual_percent: f64,
    /// where the worst was found: per mode (frequency factor, damping factor)
    pub worst_at: Vec<(f64, f64)>,
    pub within_tolerance: bool,
}

/// The recommendation.
#[derive(Debug, Clone, Serialize)]
pub struct Recommendation {
    pub band: Band,
    pub tolerance_percent: f64,
    pub monte_carlo_samples: usize,
    pub seed: u64,
    /// flexible modes varied (Hz, damping ratio)
    pub modes: Vec<(f64, f64)>,
    /// sorted by move time
    pub candidates: Vec<Candidate>,
    pub recommended: Option<String>,
    pub rule: String,
    /// kinds that could not be designed, and why
    pub failures: Vec<(String, String)>,
}

/// The flexible modes of `model`: `(ω, ζ)` of each upper-half-plane complex pole.
pub fn flexible(model: &Model) -> Vec<(f64, f64)> {
    model
        .poles
        .iter()
        .filter(|r| r.value.im > 0.0)
        .map(|r| (r.value.norm(), -r.value.re / r.value.norm()))
        .collect()
}

/// `model` with flexible mode `i` at `ω_i f_i`, `ζ_i z_i` (`factors[i] = (f_i, z_i)`, in the
/// order of [`flexible`]), DC gain kept.
pub fn perturbed(model: &Model, factors: &[(f64, f64)]) -> Result<Model, AnalysisError> {
    let modes = flexible(model);
    let moved = |p: Complex64| -> Option<Complex64> {
        let upper = if p.im > 0.0 { p } else { p.conj() };
        let i = model
            .poles
            .iter()
            .filter(|r| r.value.im > 0.0)
            .position(|r| r.value == upper)?;
        let (w, z) = (modes[i].0 * factors[i].0, modes[i].1 * factors[i].1);
        // an underdamped mode stays one (a damping band reaching 1 is clamped below it)
        let z = z.min(0.999_999);
        let q = Complex64::new(-z * w, w * (1.0 - z * z).sqrt());
        Some(if p.im > 0.0 { q } else { q.conj() })
    };
    let poles = model
        .poles
        .iter()
        .map(|r| {
            if r.value.im != 0.0 {
                Root::new(moved(r.value).unwrap_or(r.value), r.multiplicity)
            } else {
                *r
            }
        })
        .collect();
    Ok(Model::from_roots(
        poles,
        model.zeros.clone(),
        model.dc_gain(),
    )?)
}

/// The perturbations tried (module doc): per set, a factor pair per mode.
pub fn perturbations(modes: usize, band: Band, samples: usize, seed: u64) -> Vec<Vec<(f64, f64)>> {
    let (f, d) = (band.frequency, band.damping);
    let mut out = Vec::new();
    for i in 0..modes {
        let mut edges = Vec::new();
        for rf in [1.0 - f, 1.0 + f] {
            for rz in [1.0 - d, 1.0, 1.0 + d] {
                edges.push((rf, rz));
            }
        }
        edges.extend([(1.0, 1.0 - d), (1.0, 1.0 + d)]);
        for e in edges {
            let mut set = vec![(1.0, 1.0); modes];
            set[i] = e;
            out.push(set);
        }
    }
    if modes <= 5 {
        for c in 0..4usize.pow(modes as u32) {
            out.push(
                (0..modes)
                    .map(|i| {
                        let bits = (c >> (2 * i)) & 3;
                        (
                            if bits & 1 == 0 { 1.0 - f } else { 1.0 + f },
                            if bits & 2 == 0 { 1.0 - d } else { 1.0 + d },
                        )
                    })
                    .collect(),
            );
        }
    }
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut uniform = |half: f64| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        1.0 + half * (2.0 * ((s >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
    };
    for _ in 0..samples {
        out.push((0..modes).map(|_| (uniform(f), uniform(d))).collect());
    }
    out
}

/// The worst residual of `cmd` over `sets` on `model` (% of `dy`) and where.
fn worst(
    model: &Model,
    cmd: &Designed,
    dy: f64,
    sets: &[Vec<(f64, f64)>],
) -> (f64, Vec<(f64, f64)>) {
    let mut w = (
        residual_percent(model, cmd, dy),
        vec![(1.0, 1.0); flexible(model).len()],
    );
    for set in sets {
        if let Ok(m) = perturbed(model, set) {
            let r = residual_percent(&m, cmd, dy);
            if r > w.0 || !r.is_finite() {
                w = (r, set.clone());
            }
        }
    }
    w
}

/// Recommend among `kinds` for `problem` (module doc).
pub fn recommend(
    problem: &Problem,
    kinds: &[CommandKind],
    band: Band,
    tolerance_percent: f64,
    samples: usize,
    seed: u64,
) -> Result<Recommendation, AnalysisError> {
    let bad = |what: &str, v: f64, want: &str| AnalysisError::NotApplicable {
        kind: "recommend".into(),
        reason: format!("{what} {v}: expected {want}"),
    };
    for (what, v) in [
        ("--uncertainty", band.frequency),
        ("--damping-uncertainty", band.damping),
    ] {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(bad(what, v, "a fraction in [0, 1) (e.g. 10%)"));
        }
    }
    if !(tolerance_percent.is_finite() && tolerance_percent > 0.0) {
        return Err(bad("--max-residual", tolerance_percent, "a percentage > 0"));
    }
    let model = problem.system.to_model()?;
    let modes = flexible(&model);
    let sets = perturbations(modes.len(), band, samples, seed);
    let dy = problem.motion.dy;
    let mut candidates = Vec::new();
    let mut failures = Vec::new();
    for kind in kinds {
        match design(problem, kind) {
            Ok(cmd) => {
                let (w, at) = worst(&model, &cmd, dy, &sets);
                candidates.push(Candidate {
                    kind: cmd.kind.to_string(),
                    move_time: cmd.move_time,
                    peak_command: cmd.peak_command(),
                    nominal_residual_percent: residual_percent(&model, &cmd, dy),
                    worst_residual_percent: w,
                    worst_at: at,
                    within_tolerance: w <= tolerance_percent,
                });
            }
            Err(e) => failures.push((kind.to_string(), e.to_string())),
        }
    }
    candidates.sort_by(|a, b| a.move_time.total_cmp(&b.move_time));
    let recommended = candidates
        .iter()
        .find(|c| c.within_tolerance)
        .map(|c| c.kind.clone());
    let rule = match &recommended {
        Some(k) => format!(
            "{k}: the fastest kind whose worst residual over the band is at most {tolerance_percent} % of the move"
        ),
        None => {
            let best = candidates
                .iter()
                .min_by(|a, b| a.worst_residual_percent.total_cmp(&b.worst_residual_percent));
            format!(
                "none: no kind stays within {tolerance_percent} % over the band; the smallest worst residual is {}",
                best.map_or("-".into(), |c| format!(
                    "{} ({:.3} %)",
                    c.kind, c.worst_residual_percent
                ))
            )
        }
    };
    Ok(Recommendation {
        band,
        tolerance_percent,
        monte_carlo_samples: samples,
        seed,
        modes: modes
            .iter()
            .map(|&(w, z)| (w / (2.0 * std::f64::consts::PI), z))
            .collect(),
        candidates,
        recommended,
        rule,
        failures,
    })
}

impl Recommendation {
    /// The table and the rule as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "band: frequency ±{:.1} %, damping ±{:.1} % of each of {} modes ({} one-at-a-time edges, {} corners of all modes, {} Monte-Carlo draws of all modes, seed {}); tolerance {} % of the move; worst = the worst found\n",
            100.0 * self.band.frequency,
            100.0 * self.band.damping,
            self.modes.len(),
            8 * self.modes.len(),
            if self.modes.len() <= 5 { 4usize.pow(self.modes.len() as u32) } else { 0 },
            self.monte_carlo_samples,
            self.seed,
            self.tolerance_percent
        );
        s += &format!(
            "{:<22} {:>10} {:>10} {:>12} {:>12}  ok\n",
            "kind", "move [s]", "peak u", "nominal [%]", "worst [%]"
        );
        for c in &self.candidates {
            s += &format!(
                "{:<22} {:>10.4} {:>10.4} {:>12.4} {:>12.4}  {}\n",
                c.kind,
                c.move_time,
                c.peak_command,
                c.nominal_residual_percent,
                c.worst_residual_percent,
                if c.within_tolerance { "yes" } else { "no" }
            );
        }
        for (k, e) in &self.failures {
            s += &format!("{k}: not designed ({e})\n");
        }
        s += &format!("recommendation: {}\n", self.rule);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_identification_band_is_three_standard_errors_of_the_least_certain_mode_with_floors() {
        // mode 2 is the least certain in frequency (3 * 0.04 / 2 = 6 %), mode 1 in damping
        // (3 * 0.02 / 0.1 = 60 %)
        let b = Band::from_estimates(&[
            (1.0, Some(0.001), 0.1, Some(0.02)),
            (2.0, Some(0.04), 0.2, Some(0.001)),
        ]);
        assert!((b.frequency - 0.06).abs() < 1e-12, "{b:?}");
        assert!((b.damping - 0.6).abs() < 1e-12, "{b:?}");
        // tiny standard errors: the floors
        let b = Band::from_estimates(&[(1.0, Some(1e-9), 0.1, Some(1e-9))]);
        assert_eq!(
            (b.frequency, b.damping),
            (MIN_FREQUENCY_BAND, MIN_DAMPING_BAND)
        );
        // no standard error (a singular fit): the widest band recommend accepts
        let b = Band::from_estimates(&[(1.0, None, 0.1, Some(1e-9))]);
        assert_eq!(b.frequency, 0.9);
        // from slew identify's JSON; a file without modes says what it expected
        let v = serde_json::json!({"modes": [{"hz": 2.0, "hz_se": 0.04, "zeta": 0.2, "zeta_se": 0.001}]});
        assert!((Band::from_identify_json(&v).unwrap().frequency - 0.06).abs() < 1e-12);
        let e = Band::from_identify_json(&serde_json::json!({"x": 1})).unwrap_err();
        assert!(e.contains("slew identify --json"), "{e}");
    }

    fn mace() -> Problem {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/mace_4mode.toml"
        ))
        .unwrap();
        Problem::from_toml_str(&text).unwrap()
    }

    #[test]
    fn a_perturbed_model_moves_only_the_modes_asked_and_keeps_the_dc_gain() {
        let m = mace().system.to_model().unwrap();
        let modes = flexible(&m);
        let mut f = vec![(1.0, 1.0); modes.len()];
        f[1] = (1.1, 0.8);
        let p = perturbed(&m, &f).unwrap();
        let moved = flexible(&p);
        for (i, ((w, z), (w2, z2))) in modes.iter().zip(&moved).enumerate() {
            let (rf, rz) = f[i];
            assert!(
                (w2 / w - rf).abs() < 1e-12 && (z2 / z - rz).abs() < 1e-12,
                "mode {i}"
            );
        }
        assert!((p.dc_gain() - m.dc_gain()).abs() < 1e-12);
        // one-at-a-time edges: 8 per mode, then the draws, each inside the band
        let sets = perturbations(
            4,
            Band {
                frequency: 0.1,
                damping: 0.2,
            },
            50,
            3,
        );
        assert_eq!(sets.len(), 32 + 256 + 50);
        assert!(sets
            .iter()
            .flatten()
            .all(|&(a, b)| (0.9 - 1e-12..=1.1 + 1e-12).contains(&a)
                && (0.8 - 1e-12..=1.2 + 1e-12).contains(&b)));
        assert_eq!(
            sets,
            perturbations(
                4,
                Band {
                    frequency: 0.1,
                    damping: 0.2
                },
                50,
                3
            )
        );
    }
}
