//! The linear SISO model: poles, zeros and gain of G(s).

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::{ModelError, StateSpace};

/// A root of a polynomial with its multiplicity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Root {
    /// Location in the s-plane.
    pub value: Complex64,
    /// How many times the root occurs (>= 1).
    pub multiplicity: usize,
}

impl Root {
    /// A root of the given multiplicity.
    pub fn new(value: Complex64, multiplicity: usize) -> Self {
        Self {
            value,
            multiplicity,
        }
    }

    /// True for a root at s = 0 (a rigid-body pole or zero).
    pub fn is_origin(&self) -> bool {
        self.value.re == 0.0 && self.value.im == 0.0
    }
}

/// G(s) = gain · Π (s − z_k)^{m_k} / Π (s − p_i)^{q_i}; complex roots are listed
/// with their conjugates, each with its own multiplicity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Poles with multiplicity (conjugates listed explicitly).
    pub poles: Vec<Root>,
    /// Zeros with multiplicity (conjugates listed explicitly).
    pub zeros: Vec<Root>,
    /// Leading coefficient (the ZPK gain), not the DC gain.
    pub gain: f64,
}

fn count(roots: &[Root]) -> usize {
    roots.iter().map(|r| r.multiplicity).sum()
}

fn origin_count(roots: &[Root]) -> usize {
    roots
        .iter()
        .filter(|r| r.is_origin())
        .map(|r| r.multiplicity)
        .sum()
}

/// Π (−r)^m over the roots away from the origin: the value at s = 0 of the monic
/// polynomial with the origin roots removed.
fn nonorigin_product(roots: &[Root]) -> f64 {
    let mut p = Complex64::new(1.0, 0.0);
    for r in roots.iter().filter(|r| !r.is_origin()) {
        for _ in 0..r.multiplicity {
            p *= -r.value;
        }
    }
    p.re
}

impl Model {
    /// Builds a model from roots and the gain of its non-rigid part,
    /// `dc_gain = lim_{s→0} s^{rbp−rbz} G(s)`.
    pub fn from_roots(
        poles: Vec<Root>,
        zeros: Vec<Root>,
        dc_gain: f64,
    ) -> Result<Model, ModelError> {
        if !dc_gain.is_finite() || dc_gain == 0.0 {
            return Err(ModelError::Gain(dc_gain));
        }
        let gain = dc_gain * nonorigin_product(&poles) / nonorigin_product(&zeros);
        Model::new(poles, zeros, gain)
    }

    /// Builds a model from roots and leading coefficient, checking that it is proper,
    /// finite and conjugate-symmetric.
    pub fn new(poles: Vec<Root>, zeros: Vec<Root>, gain: f64) -> Result<Model, ModelError> {
        if !gain.is_finite() || gain == 0.0 {
            return Err(ModelError::Gain(gain));
        }
        for (kind, roots) in [("pole", &poles), ("zero", &zeros)] {
            for r in roots.iter() {
                if !r.value.re.is_finite() || !r.value.im.is_finite() || r.multiplicity == 0 {
                    return Err(ModelError::Parameter(format!(
                        "{kind} {} is not a finite root",
                        r.value
                    )));
                }
                if r.value.im != 0.0 {
                    let partners: usize = roots
                        .iter()
                        .filter(|o| (o.value - r.value.conj()).norm() <= 1e-12 * r.value.norm())
                        .map(|o| o.multiplicity)
                        .sum();
                    if partners != r.multiplicity {
                        return Err(ModelError::Unpaired {
                            kind,
                            value: format!("{}", r.value),
                        });
                    }
                }
            }
        }
        let (np, nz) = (count(&poles), count(&zeros));
        if nz > np {
            return Err(ModelError::Improper {
                zeros: nz,
                poles: np,
            });
        }
        if np == 0 {
            return Err(ModelError::Form(
                "the system has no poles; slew needs dynamics to shape a command for".into(),
            ));
        }
        Ok(Model { poles, zeros, gain })
    }

    /// Number of poles counted with multiplicity (the order of G).
    pub fn order(&self) -> usize {
        count(&self.poles)
    }

    /// Number of rigid-body poles (poles at the origin).
    pub fn rigid_body_poles(&self) -> usize {
        origin_count(&self.poles)
    }

    /// Number of rigid-body zeros (zeros at the origin).
    pub fn rigid_body_zeros(&self) -> usize {
        origin_count(&self.zeros)
    }

    /// Gain of the non-rigid part: `lim_{s→0} s^{rbp−rbz} G(s)` (N(0)/D(0) of eq. 3.24).
    pub fn dc_gain(&self) -> f64 {
        self.gain * nonorigin_product(&self.zeros) / nonorigin_product(&self.poles)
    }

    /// G(s) evaluated at a complex frequency.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        let mut g = Complex64::new(self.gain, 0.0);
        for z in &self.zeros {
            for _ in 0..z.multiplicity {
                g *= s - z.value;
            }
        }
        for p in &self.poles {
            for _ in 0..p.multiplicity {
                g /= s - p.value;
            }
        }
        g
    }

    /// A state-space realization (a cascade of first- and second-order sections).
    pub fn realize(&self) -> StateSpace {
        crate::realize::cascade(self)
    }
}
