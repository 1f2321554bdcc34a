//! Polynomials and their roots.
//!
//! Roots come from the eigenvalues of a balanced companion matrix (Parlett–Reinsch
//! balancing; nalgebra does none). Repeated roots come back from the eigensolver
//! split by ~|r|·ε^(1/m); they are grouped with a relative tolerance, averaged and
//! polished by Newton's method on the (m−1)-th derivative, where an m-fold root is
//! simple. Roots at the origin are taken from exact trailing zero coefficients.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Root;

/// Relative distance under which eigenvalues are candidates for one repeated root.
const CLUSTER_TOL: f64 = 1e-4;

/// Evaluates the `k`-th derivative of the polynomial `c` (highest power first) at `x`.
pub fn eval_derivative(c: &[f64], k: usize, x: Complex64) -> Complex64 {
    let n = c.len().saturating_sub(1);
    if k > n {
        return Complex64::new(0.0, 0.0);
    }
    let mut acc = Complex64::new(0.0, 0.0);
    for (i, &ci) in c.iter().enumerate().take(n + 1 - k) {
        let power = n - i;
        // d^k/dx^k x^power = power!/(power-k)! x^(power-k)
        let mut f = 1.0;
        for j in 0..k {
            f *= (power - j) as f64;
        }
        acc = acc * x + ci * f;
    }
    acc
}

/// Multiplies out monic factors `prod (s - r_i)` into real coefficients, highest first.
pub fn from_roots(roots: &[Root]) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for r in roots {
        for _ in 0..r.multiplicity {
            let mut next = vec![Complex64::new(0.0, 0.0); c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i] += ci;
                next[i + 1] -= ci * r.value;
            }
            c = next;
        }
    }
    c.iter().map(|z| z.re).collect()
}

/// Roots of a real polynomial (highest power first, leading coefficient non-zero),
/// grouped with multiplicity. Conjugate pairs are returned exactly conjugate.
pub fn roots(coeffs: &[f64]) -> Vec<Root> {
    let mut c: Vec<f64> = coeffs.to_vec();
    let mut out = Vec::new();
    // Exact roots at the origin from trailing zero coefficients.
    let mut at_origin = 0;
    while c.len() > 1 && *c.last().unwrap_or(&1.0) == 0.0 {
        c.pop();
        at_origin += 1;
    }
    if at_origin > 0 {
        out.push(Root::new(Complex64::new(0.0, 0.0), at_origin));
    }
    let n = c.len() - 1;
    if n == 0 {
        return out;
    }
    let lead = c[0];
    let monic: Vec<f64> = c.iter().map(|x| x / lead).collect();
    let mut comp = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        comp[(0, j)] = -monic[j + 1];
    }
    for i in 1..n {
        comp[(i, i - 1)] = 1.0;
    }
    balance(&mut comp);
    let eig: Vec<Complex64> = comp.complex_eigenvalues().iter().copied().collect();
    out.extend(cluster_and_polish(&monic, eig));
    out
}

/// Groups nearby eigenvalues into repeated roots, polishes them and makes the
/// result conjugate-symmetric.
fn cluster_and_polish(monic: &[f64], eig: Vec<Complex64>) -> Vec<Root> {
    let scale = eig.iter().map(|z| z.norm()).fold(0.0, f64::max).max(1e-300);
    let mut used = vec![false; eig.len()];
    let mut clusters: Vec<Vec<Complex64>> = Vec::new();
    for i in 0..eig.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let mut members = vec![eig[i]];
        // Transitive closure: a split repeated root may spread around its centre.
        let mut k = 0;
        while k < members.len() {
            let c = members[k];
            for j in 0..eig.len() {
                if !used[j]
                    && (eig[j] - c).norm()
                        <= CLUSTER_TOL * c.norm().max(eig[j].norm()).max(1e-12 * scale)
                {
                    used[j] = true;
                    members.push(eig[j]);
                }
            }
            k += 1;
        }
        clusters.push(members);
    }
    let mut roots: Vec<Root> = Vec::new();
    for members in clusters {
        let m = members.len();
        let mut mean = members.iter().sum::<Complex64>() / m as f64;
        if mean.im.abs() <= CLUSTER_TOL * mean.norm().max(1e-12 * scale) {
            mean.im = 0.0;
        }
        if mean.im < 0.0 {
            continue; // the upper half-plane partner stands for the pair
        }
        let polished = polish(monic, mean, m).map(|r| {
            if mean.im == 0.0 {
                Complex64::new(r.re, 0.0)
            } else {
                r
            }
        });
        match polished {
            Some(r) if verify_multiplicity(monic, r, m) => roots.push(Root::new(r, m)),
            _ => {
                for z in members
                    .into_iter()
                    .filter(|z| z.im >= 0.0 || mean.im == 0.0)
                {
                    let z = if mean.im == 0.0 {
                        Complex64::new(z.re, 0.0)
                    } else {
                        z
                    };
                    let r = polish(monic, z, 1).unwrap_or(z);
                    let r = if mean.im == 0.0 {
                        Complex64::new(r.re, 0.0)
                    } else {
                        r
                    };
                    roots.push(Root::new(r, 1));
                }
            }
        }
    }
    let mut full = Vec::with_capacity(roots.len() * 2);
    for r in roots {
        full.push(r);
        if r.value.im > 0.0 {
            full.push(Root::new(r.value.conj(), r.multiplicity));
        }
    }
    full
}

/// Newton's method on the (m−1)-th derivative, where an m-fold root is simple.
fn polish(monic: &[f64], start: Complex64, m: usize) -> Option<Complex64> {
    let k = m - 1;
    let mut x = start;
    for _ in 0..50 {
        let f = eval_derivative(monic, k, x);
        let df = eval_derivative(monic, k + 1, x);
        if df.norm() == 0.0 {
            break;
        }
        let step = f / df;
        x -= step;
        if !x.re.is_finite() || !x.im.is_finite() {
            return None;
        }
        if step.norm() <= 1e-16 * x.norm().max(1e-300) {
            break;
        }
    }
    Some(x)
}

/// Checks that `p^(j)(r)` is negligible for `j < m`, relative to the size of the
/// terms that make it up.
fn verify_multiplicity(monic: &[f64], r: Complex64, m: usize) -> bool {
    if m == 1 {
        return true;
    }
    let abs: Vec<f64> = monic.iter().map(|c| c.abs()).collect();
    let rn = Complex64::new(r.norm(), 0.0);
    (0..m).all(|j| {
        let v = eval_derivative(monic, j, r).norm();
        let size = eval_derivative(&abs, j, rn).norm().max(1e-300);
        // p(r) must vanish to rounding; distinct roots δ apart leave p ≈ (δ/2)²·p''/2,
        // so roots closer than ~1e-6 relative count as one repeated root.
        let tol = if j == 0 { 1e-13 } else { 1e-9 };
        v <= tol * size
    })
}

/// Parlett–Reinsch balancing by powers of two (LAPACK xGEBAL without permutation).
fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    let radix = 2.0_f64;
    let mut converged = false;
    let mut sweeps = 0;
    while !converged && sweeps < 100 {
        converged = true;
        sweeps += 1;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut cc = c;
            let mut rr = r;
            while cc < rr / radix {
                cc *= radix;
                rr /= radix;
                f *= radix;
            }
            while cc >= rr * radix {
                cc /= radix;
                rr *= radix;
                f /= radix;
            }
            if (cc + rr) < 0.95 * s {
                converged = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                }
                for j in 0..n {
                    a[(j, i)] *= f;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn simple_roots_of_spring_mass_denominator() {
        // s (2 s^3 + 4.4 s^2 + 6.8 s + 2), eq. 4.49
        let r = roots(&[2.0, 4.4, 6.8, 2.0, 0.0]);
        assert_eq!(r.iter().map(|r| r.multiplicity).sum::<usize>(), 4);
        assert!(r.iter().any(|r| r.value == c(0.0, 0.0)));
        for root in &r {
            let v = eval_derivative(&[2.0, 4.4, 6.8, 2.0, 0.0], 0, root.value);
            assert!(v.norm() < 1e-12, "{root:?} -> {v}");
        }
    }

    #[test]
    fn repeated_roots_are_grouped_and_polished() {
        let want = [
            Root::new(c(-1.5, 2.0), 3),
            Root::new(c(-1.5, -2.0), 3),
            Root::new(c(-0.5, 0.0), 2),
        ];
        let coeffs = from_roots(&want);
        let got = roots(&coeffs);
        assert_eq!(got.len(), 3, "{got:?}");
        for w in &want {
            let g = got
                .iter()
                .find(|g| (g.value - w.value).norm() < 1e-9)
                .expect("root found");
            assert_eq!(g.multiplicity, w.multiplicity);
            assert!((g.value - w.value).norm() < 1e-12, "{g:?}");
        }
    }

    #[test]
    fn close_but_distinct_roots_stay_distinct() {
        let want = [Root::new(c(-1.0, 0.0), 1), Root::new(c(-1.00001, 0.0), 1)];
        let got = roots(&from_roots(&want));
        assert_eq!(got.len(), 2, "{got:?}");
    }

    #[test]
    fn trailing_zeros_are_exact_rigid_body_roots() {
        let got = roots(&[1.0, 3.0, 0.0, 0.0]);
        let origin = got.iter().find(|r| r.value == c(0.0, 0.0)).expect("origin");
        assert_eq!(origin.multiplicity, 2);
    }
}
