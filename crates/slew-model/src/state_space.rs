//! State-space systems and their exact zero-order-hold discretisation.

use nalgebra::{DMatrix, DVector, RowDVector};
use num_complex::Complex64;

/// ẋ = A x + B u, y = C x + D u (single input, single output).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub c: RowDVector<f64>,
    pub d: f64,
}

/// x[k+1] = Φ x[k] + Γ u[k] for an input held constant over one period.
#[derive(Debug, Clone, PartialEq)]
pub struct Zoh {
    /// Φ = e^{A h}.
    pub phi: DMatrix<f64>,
    /// Γ = ∫₀ʰ e^{A s} ds B.
    pub gamma: DVector<f64>,
}

impl Zoh {
    /// Advances the state by one period with the input held at `u`.
    pub fn step(&self, x: &mut DVector<f64>, u: f64) {
        let next = &self.phi * &*x + &self.gamma * u;
        *x = next;
    }

    /// `next = Φ x + Γ u` without allocating, for loops over many periods (keep two buffers
    /// and swap them). Row i is `(Σ_j Φ_ij x_j) + Γ_i u`, the products summed in the order of
    /// j; Φ is read column by column, as it is stored. Panics unless `x` and `next` have one
    /// entry per state.
    pub fn advance(&self, x: &[f64], u: f64, next: &mut [f64]) {
        let n = self.gamma.len();
        assert!(
            x.len() == n && next.len() == n,
            "Zoh::advance: {n} states, x has {}, next {}",
            x.len(),
            next.len()
        );
        // -0.0 is the identity of addition (as in `Iterator::sum`): row i starts exactly at
        // Φ_i0 x_0
        next.fill(-0.0);
        for (column, &xj) in self.phi.as_slice().chunks_exact(n.max(1)).zip(x) {
            for (ni, &p) in next.iter_mut().zip(column) {
                *ni += p * xj;
            }
        }
        for (ni, &g) in next.iter_mut().zip(self.gamma.iter()) {
            *ni += g * u;
        }
    }
}

impl StateSpace {
    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Exact discretisation for a held input: the top blocks of
    /// `exp([[A, B], [0, 0]] h) = [[Φ, Γ], [0, 1]]` (Van Loan).
    ///
    /// A matrix with a non-finite entry (or a product `A h` that overflows) gives `Φ` and `Γ`
    /// full of NaN: nalgebra's scaling and squaring would square `2^64` times on an infinite
    /// norm, that is, never return.
    pub fn zoh(&self, h: f64) -> Zoh {
        let n = self.order();
        let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&self.a);
        m.view_mut((0, n), (n, 1)).copy_from(&self.b);
        m *= h;
        if !m.iter().all(|v| v.is_finite()) {
            return Zoh {
                phi: DMatrix::from_element(n, n, f64::NAN),
                gamma: DVector::from_element(n, f64::NAN),
            };
        }
        let e = m.exp();
        Zoh {
            phi: e.view((0, 0), (n, n)).into_owned(),
            gamma: e.view((0, n), (n, 1)).column(0).into_owned(),
        }
    }

    /// y = C x + D u.
    pub fn output(&self, x: &DVector<f64>, u: f64) -> f64 {
        (&self.c * x)[0] + self.d * u
    }

    /// d/dt (C x) = C (A x + B u): the output rate without the feedthrough term.
    pub fn output_rate(&self, x: &DVector<f64>, u: f64) -> f64 {
        let xdot = &self.a * x + &self.b * u;
        (&self.c * xdot)[0]
    }

    /// C (sI − A)⁻¹ B + D at a complex frequency.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        let n = self.order();
        if n == 0 {
            return Complex64::new(self.d, 0.0);
        }
        let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
            let diag = if i == j { s } else { Complex64::new(0.0, 0.0) };
            diag - Complex64::new(self.a[(i, j)], 0.0)
        });
        let b = DVector::<Complex64>::from_fn(n, |i, _| Complex64::new(self.b[i], 0.0));
        match m.lu().solve(&b) {
            Some(x) => {
                let mut y = Complex64::new(self.d, 0.0);
                for i in 0..n {
                    y += self.c[i] * x[i];
                }
                y
            }
            None => Complex64::new(f64::INFINITY, 0.0),
        }
    }

    /// The series connection `u → self → next → y`.
    pub fn series(&self, next: &StateSpace) -> StateSpace {
        let (n1, n2) = (self.order(), next.order());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&next.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&next.b * &self.c));
        let mut b = DVector::zeros(n1 + n2);
        b.rows_mut(0, n1).copy_from(&self.b);
        b.rows_mut(n1, n2).copy_from(&(&next.b * self.d));
        let mut c = RowDVector::zeros(n1 + n2);
        c.columns_mut(0, n1).copy_from(&(&self.c * next.d));
        c.columns_mut(n1, n2).copy_from(&next.c);
        StateSpace {
            a,
            b,
            c,
            d: self.d * next.d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_an_overflowing_matrix_is_nan_not_a_hang() {
        let ss = StateSpace {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1e200 * 1e200, -1.0]),
            b: DVector::from_vec(vec![0.0, 1.0]),
            c: RowDVector::from_vec(vec![1.0, 0.0]),
            d: 0.0,
        };
        let z = ss.zoh(0.002);
        assert!(z.phi.iter().chain(z.gamma.iter()).all(|v| v.is_nan()));
    }

    #[test]
    fn advance_is_step_without_allocating() {
        let ss = StateSpace {
            a: DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0]),
            b: DVector::from_vec(vec![0.0, 0.0, 1.0]),
            c: RowDVector::from_vec(vec![1.0, 0.0, 0.0]),
            d: 0.0,
        };
        let z = ss.zoh(0.01);
        let mut x = DVector::zeros(3);
        let (mut a, mut b) = (vec![0.0; 3], vec![0.0; 3]);
        for k in 0..200 {
            let u = (k as f64 * 0.1).sin();
            z.step(&mut x, u);
            z.advance(&a, u, &mut b);
            std::mem::swap(&mut a, &mut b);
            for i in 0..3 {
                assert!(
                    (x[i] - a[i]).abs() <= 1e-15 * x[i].abs().max(1e-3),
                    "{k} {i}"
                );
            }
        }
        assert!(a.iter().any(|v| v.abs() > 1e-3), "the state moved: {a:?}");
    }

    #[test]
    #[should_panic(expected = "3 states, x has 2")]
    fn advance_refuses_a_state_of_another_size() {
        let z = Zoh {
            phi: DMatrix::identity(3, 3),
            gamma: DVector::zeros(3),
        };
        z.advance(&[0.0; 2], 1.0, &mut [0.0; 3]);
    }

    #[test]
    fn zoh_of_an_integrator_is_exact() {
        let ss = StateSpace {
            a: DMatrix::zeros(1, 1),
            b: DVector::from_element(1, 1.0),
            c: RowDVector::from_element(1, 1.0),
            d: 0.0,
        };
        let z = ss.zoh(0.25);
        let mut x = DVector::zeros(1);
        for _ in 0..4 {
            z.step(&mut x, 2.0);
        }
        assert!((x[0] - 2.0).abs() < 1e-15);
    }

    #[test]
    fn zoh_of_a_first_order_lag_matches_closed_form() {
        let ss = StateSpace {
            a: DMatrix::from_element(1, 1, -3.0),
            b: DVector::from_element(1, 3.0),
            c: RowDVector::from_element(1, 1.0),
            d: 0.0,
        };
        let z = ss.zoh(0.1);
        assert!((z.phi[(0, 0)] - (-0.3f64).exp()).abs() < 1e-15);
        assert!((z.gamma[0] - (1.0 - (-0.3f64).exp())).abs() < 1e-15);
    }
}
