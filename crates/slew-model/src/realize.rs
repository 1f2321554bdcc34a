//! A well-scaled state-space realization of a [`Model`] as a cascade of first- and
//! second-order sections.
//!
//! Companion forms of high-order polynomials are badly scaled (MACE's denominator
//! spans 13 decades); a cascade of sections, each scaled to unit DC gain and with
//! its position state scaled by the section's natural frequency, keeps every entry
//! of A within a few orders of magnitude of the modal frequencies.

use nalgebra::{DMatrix, DVector, RowDVector};
use num_complex::Complex64;

use crate::{Model, Root, StateSpace};

/// A monic factor of degree one (`[a0]`: s + a0) or two (`[a1, a0]`: s² + a1 s + a0).
#[derive(Debug, Clone)]
struct Factor(Vec<f64>);

fn factors(roots: &[Root]) -> Vec<Factor> {
    let mut quad = Vec::new();
    let mut lin = Vec::new();
    for r in roots {
        for _ in 0..r.multiplicity {
            if r.value.im > 0.0 {
                quad.push(Factor(vec![-2.0 * r.value.re, r.value.norm_sqr()]));
            } else if r.value.im == 0.0 {
                lin.push(r.value.re);
            }
        }
    }
    // Pair real roots into quadratics, leaving at most one linear factor.
    lin.sort_by(|a, b| b.partial_cmp(a).unwrap_or(std::cmp::Ordering::Equal));
    let mut it = lin.chunks(2);
    let mut out = quad;
    for ch in &mut it {
        if ch.len() == 2 {
            out.push(Factor(vec![-(ch[0] + ch[1]), ch[0] * ch[1]]));
        } else {
            out.push(Factor(vec![-ch[0]]));
        }
    }
    out
}

/// One section `num(s)/den(s)` with deg num <= deg den.
fn section(den: &Factor, num: Option<&Factor>) -> StateSpace {
    // Numerator as full coefficients of the same length as den+1, highest first.
    let d = den.0.len();
    let mut b = vec![0.0; d + 1];
    match num {
        Some(Factor(n)) => {
            let nd = n.len();
            b[d - nd] = 1.0;
            b[d - nd + 1..].copy_from_slice(n);
        }
        None => b[d] = 1.0,
    }
    // Unit DC gain for sections without roots at the origin.
    let den0 = *den.0.last().unwrap_or(&0.0);
    let num0 = b[d];
    if den0 != 0.0 && num0 != 0.0 {
        let g = den0 / num0;
        b.iter_mut().for_each(|x| *x *= g);
    }
    if d == 1 {
        let a0 = den.0[0];
        let (b1, b0) = (b[0], b[1]);
        return StateSpace {
            a: DMatrix::from_element(1, 1, -a0),
            b: DVector::from_element(1, 1.0),
            c: RowDVector::from_element(1, b0 - b1 * a0),
            d: b1,
        };
    }
    let (a1, a0) = (den.0[0], den.0[1]);
    let (b2, b1, b0) = (b[0], b[1], b[2]);
    if a0 > 0.0 {
        let w = a0.sqrt();
        StateSpace {
            a: DMatrix::from_row_slice(2, 2, &[0.0, w, -w, -a1]),
            b: DVector::from_row_slice(&[0.0, 1.0]),
            c: RowDVector::from_row_slice(&[(b0 - b2 * a0) / w, b1 - b2 * a1]),
            d: b2,
        }
    } else {
        StateSpace {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -a0, -a1]),
            b: DVector::from_row_slice(&[0.0, 1.0]),
            c: RowDVector::from_row_slice(&[b0 - b2 * a0, b1 - b2 * a1]),
            d: b2,
        }
    }
}

/// Realizes G(s) as a cascade of sections; the overall gain sits on the output.
pub(crate) fn cascade(model: &Model) -> StateSpace {
    let dens = factors(&model.poles);
    let mut nums = factors(&model.zeros);
    // Quadratic numerators go with quadratic denominators, a linear one with the
    // linear denominator if there is one, else with a quadratic left without.
    nums.sort_by_key(|f| std::cmp::Reverse(f.0.len()));
    let mut assigned: Vec<Option<Factor>> = vec![None; dens.len()];
    for n in nums {
        let slot = (0..dens.len())
            .filter(|&i| assigned[i].is_none() && dens[i].0.len() >= n.0.len())
            .min_by_key(|&i| dens[i].0.len() - n.0.len());
        match slot {
            Some(i) => assigned[i] = Some(n),
            None => {
                // Two linear numerators left for one quadratic: cannot happen for a
                // proper model because real roots are paired above.
                unreachable!("proper model always has a section for each numerator factor")
            }
        }
    }
    let mut sys: Option<StateSpace> = None;
    for (den, num) in dens.iter().zip(assigned.iter()) {
        let s = section(den, num.as_ref());
        sys = Some(match sys {
            None => s,
            Some(prev) => prev.series(&s),
        });
    }
    let mut sys = sys.unwrap_or_else(|| StateSpace {
        a: DMatrix::zeros(0, 0),
        b: DVector::zeros(0),
        c: RowDVector::zeros(0),
        d: 1.0,
    });
    // Overall gain: match G at a test point away from every root.
    let s0 = Complex64::new(0.0, 0.0);
    let probe = if model
        .poles
        .iter()
        .chain(model.zeros.iter())
        .any(|r| r.is_origin())
    {
        let scale = model
            .poles
            .iter()
            .map(|r| r.value.norm())
            .fold(1.0, f64::max);
        Complex64::new(0.37 * scale, 0.91 * scale)
    } else {
        s0
    };
    let want = model.eval(probe);
    let have = sys.eval(probe);
    let k = (want / have).re;
    sys.c *= k;
    sys.d *= k;
    sys
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SystemSpec;

    fn check(spec: SystemSpec) {
        let m = spec.to_model().unwrap();
        let ss = m.realize();
        assert_eq!(ss.order(), m.order());
        for s in [
            Complex64::new(0.1, 0.3),
            Complex64::new(-0.7, 2.0),
            Complex64::new(3.0, -9.0),
        ] {
            let (g, h) = (m.eval(s), ss.eval(s));
            assert!(
                (g - h).norm() <= 1e-9 * g.norm().max(1e-12),
                "{s}: {g} vs {h}"
            );
        }
    }

    #[test]
    fn realizations_match_their_transfer_functions() {
        check(SystemSpec {
            num: Some(vec![2.0, 0.8, 2.0]),
            den: Some(vec![2.0, 4.4, 6.8, 2.0, 0.0]),
            ..Default::default()
        });
        check(SystemSpec {
            num: Some(vec![1.0, 2.0]),
            den: Some(vec![1.0, 0.0, 0.0]),
            ..Default::default()
        });
        check(SystemSpec {
            num: Some(vec![1.0, 3.0, 2.0]),
            den: Some(vec![1.0, 6.0, 11.0, 6.0]),
            ..Default::default()
        });
        use crate::Mode;
        check(SystemSpec {
            modes: Some(vec![
                Mode {
                    hz: 1.55,
                    zeta: 0.04,
                },
                Mode {
                    hz: 3.86,
                    zeta: 0.22,
                },
                Mode {
                    hz: 4.03,
                    zeta: 0.46,
                },
                Mode {
                    hz: 7.43,
                    zeta: 0.03,
                },
            ]),
            zero_modes: Some(vec![
                Mode {
                    hz: 1.6,
                    zeta: 0.05,
                },
                Mode {
                    hz: 4.52,
                    zeta: 0.14,
                },
                Mode {
                    hz: 7.39,
                    zeta: 0.04,
                },
                Mode {
                    hz: 11.8,
                    zeta: 0.04,
                },
            ]),
            ..Default::default()
        });
    }
}
