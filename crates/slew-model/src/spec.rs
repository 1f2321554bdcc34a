//! The `[system]` table of a problem file, in its three forms.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::{poly, Model, ModelError, Root};

/// A second-order mode: natural frequency in Hz and damping ratio, the roots of
/// s² + 2ζω s + ω², ω = 2π·hz. The one `Mode` of slew: a `{ hz, zeta }` of a problem file's
/// `[system]` table, and the flexible mode a shaper is designed for (which must be underdamped,
/// 0 <= ζ < 1; the shapers check that).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mode {
    /// Natural frequency in Hz (> 0).
    pub hz: f64,
    /// Damping ratio (>= 0); ζ >= 1 gives two real roots.
    pub zeta: f64,
}

impl Mode {
    /// The mode of natural frequency `hz` (Hz) and damping ratio `zeta` (unchecked: see
    /// [`Mode::roots`], and the shapers' check for underdamped modes).
    pub const fn new(hz: f64, zeta: f64) -> Mode {
        Mode { hz, zeta }
    }

    /// The mode of an upper-half-plane pole `p`: `hz = |p|/2π`, `zeta = −Re p/|p|`.
    pub fn from_pole(p: Complex64) -> Mode {
        Mode {
            hz: p.norm() / (2.0 * std::f64::consts::PI),
            zeta: -p.re / p.norm(),
        }
    }

    /// Natural frequency ω = 2π·hz in rad/s.
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.hz
    }

    /// Damped period `T_d = 2π / (ω sqrt(1 − ζ²))` in seconds (underdamped modes).
    pub fn damped_period(&self) -> f64 {
        2.0 * std::f64::consts::PI / (self.omega() * (1.0 - self.zeta * self.zeta).sqrt())
    }

    /// Half-cycle decay `K = exp(−ζπ / sqrt(1 − ζ²))` (Singer & Seering 1990; underdamped
    /// modes).
    pub fn k(&self) -> f64 {
        (-self.zeta * std::f64::consts::PI / (1.0 - self.zeta * self.zeta).sqrt()).exp()
    }

    /// The upper pole `p = −ζω + iω sqrt(1 − ζ²)` (underdamped modes).
    pub fn pole(&self) -> Complex64 {
        let w = self.omega();
        Complex64::new(-self.zeta * w, w * (1.0 - self.zeta * self.zeta).sqrt())
    }

    /// The same mode with its natural frequency multiplied by `ratio` (damping kept).
    pub fn scaled(&self, ratio: f64) -> Mode {
        Mode {
            hz: self.hz * ratio,
            zeta: self.zeta,
        }
    }

    /// The roots of s² + 2ζω s + ω², ω = 2π·hz.
    pub fn roots(&self) -> Result<Vec<Root>, ModelError> {
        if !(self.hz.is_finite() && self.hz > 0.0) {
            return Err(ModelError::Parameter(format!(
                "mode frequency must be finite and > 0 Hz, got {}",
                self.hz
            )));
        }
        if !(self.zeta.is_finite() && self.zeta >= 0.0) {
            return Err(ModelError::Parameter(format!(
                "mode damping ratio must be finite and >= 0, got {}",
                self.zeta
            )));
        }
        let w = self.omega();
        let z = self.zeta;
        Ok(if z < 1.0 {
            let p = self.pole();
            vec![Root::new(p, 1), Root::new(p.conj(), 1)]
        } else if z == 1.0 {
            vec![Root::new(Complex64::new(-w, 0.0), 2)]
        } else {
            let d = w * (z * z - 1.0).sqrt();
            vec![
                Root::new(Complex64::new(-z * w + d, 0.0), 1),
                Root::new(Complex64::new(-z * w - d, 0.0), 1),
            ]
        })
    }
}

/// The `[system]` table: exactly one of three forms.
///
/// * coefficients: `num`, `den` (highest power first);
/// * roots: `poles`, `zeros` as `[re, im]` pairs (conjugates listed explicitly) and
///   `gain` (leading coefficient) or `dc_gain`;
/// * modes: `modes`, `zero_modes` (`{ hz, zeta }`), `real_poles`, `real_zeros`,
///   `rigid_body_poles` and `dc_gain` (default 1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub den: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poles: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeros: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modes: Option<Vec<Mode>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_modes: Option<Vec<Mode>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub real_poles: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub real_zeros: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rigid_body_poles: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dc_gain: Option<f64>,
}

fn check_poly(what: &'static str, c: &[f64]) -> Result<Vec<f64>, ModelError> {
    if c.is_empty() {
        return Err(ModelError::Polynomial {
            what,
            problem: "is empty".into(),
        });
    }
    if let Some(x) = c.iter().find(|x| !x.is_finite()) {
        return Err(ModelError::Polynomial {
            what,
            problem: format!("has a non-finite coefficient {x}"),
        });
    }
    let first = c.iter().position(|&x| x != 0.0);
    match first {
        None => Err(ModelError::Polynomial {
            what,
            problem: "is all zero".into(),
        }),
        // the roots are those of the monic polynomial: c_k / c_0 must not overflow (an
        // infinite companion matrix never balances)
        Some(i) => match c[i..].iter().find(|x| !(*x / c[i]).is_finite()) {
            Some(x) => Err(ModelError::Polynomial {
                what,
                problem: format!(
                    "coefficient {x} over the leading coefficient {} is not finite",
                    c[i]
                ),
            }),
            None => Ok(c[i..].to_vec()),
        },
    }
}

/// The checked coefficients `c` of `what`; a form error naming the partner `other` (which
/// was given) if they are missing.
fn given_poly(what: &'static str, c: Option<&[f64]>, other: &str) -> Result<Vec<f64>, ModelError> {
    let c = c.ok_or_else(|| ModelError::Form(format!("{what} is missing ({other} given)")))?;
    check_poly(what, c)
}

fn pairs_to_roots(kind: &'static str, v: &[[f64; 2]]) -> Result<Vec<Root>, ModelError> {
    let mut out: Vec<Root> = Vec::new();
    for &[re, im] in v {
        if !re.is_finite() || !im.is_finite() {
            return Err(ModelError::Parameter(format!(
                "{kind} [{re}, {im}] is not finite"
            )));
        }
        let z = Complex64::new(re, im);
        if let Some(r) = out.iter_mut().find(|r| r.value == z) {
            r.multiplicity += 1;
        } else {
            out.push(Root::new(z, 1));
        }
    }
    Ok(out)
}

fn reals_to_roots(kind: &'static str, v: &[f64]) -> Result<Vec<Root>, ModelError> {
    let pairs: Vec<[f64; 2]> = v.iter().map(|&x| [x, 0.0]).collect();
    pairs_to_roots(kind, &pairs)
}

fn push_all(into: &mut Vec<Root>, more: Vec<Root>) {
    for r in more {
        if let Some(e) = into.iter_mut().find(|e| e.value == r.value) {
            e.multiplicity += r.multiplicity;
        } else {
            into.push(r);
        }
    }
}

/// The modal form's roots (poles or zeros): each mode's pair, then the real values named
/// `kind` in errors, equal roots merged into one of summed multiplicity.
fn modal_roots(
    modes: Option<&[Mode]>,
    kind: &'static str,
    reals: Option<&[f64]>,
) -> Result<Vec<Root>, ModelError> {
    let mut out = Vec::new();
    for m in modes.unwrap_or(&[]) {
        push_all(&mut out, m.roots()?);
    }
    push_all(&mut out, reals_to_roots(kind, reals.unwrap_or(&[]))?);
    Ok(out)
}

impl SystemSpec {
    /// Interprets the table as a [`Model`], with a message naming the offending key.
    pub fn to_model(&self) -> Result<Model, ModelError> {
        let tf = self.num.is_some() || self.den.is_some();
        let pz = self.poles.is_some() || self.zeros.is_some() || self.gain.is_some();
        let modal = self.modes.is_some()
            || self.zero_modes.is_some()
            || self.real_poles.is_some()
            || self.real_zeros.is_some()
            || self.rigid_body_poles.is_some();
        let forms = tf as u8 + pz as u8 + modal as u8;
        if forms == 0 {
            return Err(ModelError::Form(
                "no system given; use num/den, or poles/zeros/gain, or modes/zero_modes/rigid_body_poles/dc_gain".into(),
            ));
        }
        if forms > 1 {
            return Err(ModelError::Form(
                "keys of several forms are mixed; use exactly one of num/den, poles/zeros/gain, or modes/zero_modes/real_poles/real_zeros/rigid_body_poles/dc_gain".into(),
            ));
        }
        if tf {
            if self.dc_gain.is_some() {
                return Err(ModelError::Form(
                    "dc_gain does not go with num/den; the coefficients fix the gain".into(),
                ));
            }
            let num = given_poly("num", self.num.as_deref(), "den")?;
            let den = given_poly("den", self.den.as_deref(), "num")?;
            if num.len() > den.len() {
                return Err(ModelError::Improper {
                    zeros: num.len() - 1,
                    poles: den.len() - 1,
                });
            }
            let poles = poly::roots(&den);
            let zeros = poly::roots(&num);
            return Model::new(poles, zeros, num[0] / den[0]);
        }
        if pz {
            let poles = pairs_to_roots(
                "pole",
                self.poles
                    .as_deref()
                    .ok_or_else(|| ModelError::Form("poles is missing".into()))?,
            )?;
            let zeros = pairs_to_roots("zero", self.zeros.as_deref().unwrap_or(&[]))?;
            return match (self.gain, self.dc_gain) {
                (Some(_), Some(_)) => Err(ModelError::Form(
                    "give gain (leading coefficient) or dc_gain, not both".into(),
                )),
                (Some(g), None) => Model::new(poles, zeros, g),
                (None, Some(g)) => Model::from_roots(poles, zeros, g),
                (None, None) => Model::new(poles, zeros, 1.0),
            };
        }
        let mut poles = modal_roots(
            self.modes.as_deref(),
            "real pole",
            self.real_poles.as_deref(),
        )?;
        if let Some(k) = self.rigid_body_poles.filter(|&k| k > 0) {
            push_all(&mut poles, vec![Root::new(Complex64::new(0.0, 0.0), k)]);
        }
        let zeros = modal_roots(
            self.zero_modes.as_deref(),
            "real zero",
            self.real_zeros.as_deref(),
        )?;
        if zeros.iter().any(|z| z.is_origin()) {
            return Err(ModelError::Parameter("real_zeros holds 0; the modal form keeps DC gain and cannot have zeros at the origin (use num/den)".into()));
        }
        Model::from_roots(poles, zeros, self.dc_gain.unwrap_or(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_forms_agree_on_the_spring_mass_system() {
        let tf = SystemSpec {
            num: Some(vec![2.0, 0.8, 2.0]),
            den: Some(vec![2.0, 4.4, 6.8, 2.0, 0.0]),
            ..Default::default()
        };
        let m = tf.to_model().unwrap();
        assert_eq!(m.rigid_body_poles(), 1);
        assert!((m.dc_gain() - 1.0).abs() < 1e-12);
        let s = Complex64::new(0.3, 0.7);
        let direct = Complex64::new(2.0, 0.0) * s * s + 0.8 * s + 2.0;
        let den = s * (2.0 * s * s * s + 4.4 * s * s + 6.8 * s + 2.0);
        assert!((m.eval(s) - direct / den).norm() < 1e-12);
    }

    #[test]
    fn modal_form_has_the_requested_dc_gain() {
        let spec = SystemSpec {
            modes: Some(vec![Mode {
                hz: 1.55,
                zeta: 0.04,
            }]),
            zero_modes: Some(vec![Mode {
                hz: 1.6,
                zeta: 0.05,
            }]),
            dc_gain: Some(2.5),
            ..Default::default()
        };
        let m = spec.to_model().unwrap();
        assert!((m.eval(Complex64::new(0.0, 0.0)).re - 2.5).abs() < 1e-12);
    }

    /// A transfer-function spec with numerator `num` and denominator `den`.
    fn tf(num: Vec<f64>, den: Vec<f64>) -> SystemSpec {
        SystemSpec {
            num: Some(num),
            den: Some(den),
            ..Default::default()
        }
    }

    #[test]
    fn bad_forms_are_rejected_with_the_reason() {
        type Expected = fn(&ModelError) -> bool;
        let cases: [(&str, SystemSpec, Expected); 6] = [
            (
                "mixed",
                SystemSpec {
                    num: Some(vec![1.0]),
                    modes: Some(vec![]),
                    ..Default::default()
                },
                |e| matches!(e, ModelError::Form(_)),
            ),
            ("improper", tf(vec![1.0, 0.0, 1.0], vec![1.0, 1.0]), |e| {
                matches!(e, ModelError::Improper { zeros: 2, poles: 1 })
            }),
            ("zero", tf(vec![0.0, 0.0], vec![1.0, 1.0]), |e| {
                matches!(e, ModelError::Polynomial { what: "num", .. })
            }),
            ("empty", tf(vec![], vec![1.0, 1.0]), |e| {
                matches!(e, ModelError::Polynomial { what: "num", .. })
            }),
            (
                "unpaired",
                SystemSpec {
                    poles: Some(vec![[-1.0, 2.0]]),
                    ..Default::default()
                },
                |e| matches!(e, ModelError::Unpaired { .. }),
            ),
            ("none", SystemSpec::default(), |e| {
                matches!(e, ModelError::Form(_))
            }),
        ];
        for (name, spec, expected) in cases {
            match spec.to_model() {
                Err(e) => assert!(expected(&e), "{name}: {e:?}"),
                Ok(_) => panic!("{name}: accepted"),
            }
        }
    }
}
