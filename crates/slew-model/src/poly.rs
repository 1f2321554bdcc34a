//! Polynomials and their roots.
//!
//! Roots come from the eigenvalues of a balanced companion matrix (Parlett–Reinsch
//! balancing; nalgebra does none). Repeated roots come back from the eigensolver
//! split by ~|r|·ε^(1/m); they are grouped with a relative tolerance, averaged and
//! polished by Newton's method on the (m−1)-th derivative, where an m-fold root is
//! simple. Roots at the origin are taken from exact trailing zero coefficients.
//!
//! **Roots on the imaginary axis.** An undamped mode s² + ω² typed as coefficients
//! comes back from the eigensolver with Re r = ±1e-17…1e-12, which the data cannot
//! resolve: rounding the coefficients (|δa_i| <= ε|a_i|) and evaluating p by Horner
//! (error <= γ_2n·S(|r|), S(x) = Σ|a_i| x^i) both move an m-fold root by up to
//!
//! ```text
//! δ_m(r) = ( m! · c·n·ε · S(|r|) / |p^(m)(r)| )^(1/m)        (c = AXIS_SAFETY)
//! ```
//!
//! (the componentwise root condition number of Gautschi/Wilkinson; for m = 1 it is
//! ε·S(|r|)/|p'(r)|). A complex root with |Re r| <= δ_m(r) is taken to lie on the
//! axis: its real part is set to exactly 0 and ω polished by Gauss–Newton on
//! ω ↦ p^(m−1)(iω). A root further out keeps its real part, so a truly unstable
//! pole (Re r = 1e-3 on a mode at 3.7 rad/s, where δ_1 ≈ 1e-14) is still unstable.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Root;

/// Relative distance under which eigenvalues are candidates for one repeated root.
const CLUSTER_TOL: f64 = 1e-4;

/// Safety factor `c` of the axis tolerance δ_m (module docs): the bound counts
/// n·ε per coefficient; `c` covers the balanced eigensolver's backward error.
const AXIS_SAFETY: f64 = 16.0;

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
            Some(r) if verify_multiplicity(monic, r, m) => {
                roots.push(Root::new(snap_to_axis(monic, r, m), m))
            }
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
                    roots.push(Root::new(snap_to_axis(monic, r, 1), 1));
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

/// δ_m(r) of the module docs: how far rounding of the coefficients and of the
/// evaluation can move an m-fold root `r` of `monic`.
pub fn root_uncertainty(monic: &[f64], r: Complex64, m: usize) -> f64 {
    let n = monic.len().saturating_sub(1).max(1);
    let abs: Vec<f64> = monic.iter().map(|c| c.abs()).collect();
    let size = eval_derivative(&abs, 0, Complex64::new(r.norm(), 0.0)).re;
    let slope = eval_derivative(monic, m, r).norm();
    let factorial: f64 = (1..=m).map(|k| k as f64).product();
    let scaled = factorial * AXIS_SAFETY * n as f64 * f64::EPSILON * size;
    if slope == 0.0 {
        return f64::INFINITY;
    }
    (scaled / slope).powf(1.0 / m as f64)
}

/// Puts a complex m-fold root within [`root_uncertainty`] of the imaginary axis
/// on it (Re = 0) and polishes ω there; other roots are returned unchanged.
fn snap_to_axis(monic: &[f64], r: Complex64, m: usize) -> Complex64 {
    if r.im == 0.0 || r.re.abs() > root_uncertainty(monic, r, m) {
        return r;
    }
    Complex64::new(0.0, polish_on_axis(monic, r.im, m))
}

/// Gauss–Newton on f(ω) = p^(m−1)(iω), complex-valued in one real unknown:
/// ω ← ω − Re(conj(f')·f)/|f'|², f' = i·p^(m)(iω). At an exact axis root f vanishes
/// and this is Newton's method; for rounded data it finds the point of the axis
/// where |f| is least.
fn polish_on_axis(monic: &[f64], start: f64, m: usize) -> f64 {
    let i = Complex64::new(0.0, 1.0);
    let mut w = start;
    for _ in 0..50 {
        let s = Complex64::new(0.0, w);
        let f = eval_derivative(monic, m - 1, s);
        let df = i * eval_derivative(monic, m, s);
        let d2 = df.norm_sqr();
        if d2 == 0.0 {
            break;
        }
        let step = (df.conj() * f).re / d2;
        if !step.is_finite() {
            break;
        }
        w -= step;
        if step.abs() <= 1e-16 * w.abs() {
            break;
        }
    }
    w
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

    /// Multiplies real coefficient lists (highest power first).
    fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                out[i + j] += x * y;
            }
        }
        out
    }

    #[test]
    fn undamped_roots_are_put_exactly_on_the_axis() {
        for w in [0.3f64, 3.7, 2.0 * std::f64::consts::PI * 1.55, 60.0] {
            let w2 = w * w;
            // (s^2 + w^2)(s + 2), (s^2 + w^2)(s^2 + 4w^2)(s + 0.5), s^2 (s^2 + w^2)(s + 1)
            let dens = [
                mul(&[1.0, 0.0, w2], &[1.0, 2.0]),
                mul(&mul(&[1.0, 0.0, w2], &[1.0, 0.0, 4.0 * w2]), &[1.0, 0.5]),
                mul(&mul(&[1.0, 0.0, w2], &[1.0, 1.0]), &[1.0, 0.0, 0.0]),
            ];
            for den in dens {
                let got = roots(&den);
                let axis: Vec<_> = got.iter().filter(|r| r.value.im != 0.0).collect();
                assert!(!axis.is_empty(), "{den:?}: {got:?}");
                for r in axis {
                    assert_eq!(r.value.re, 0.0, "{den:?}: {got:?}");
                    let want = [w, 2.0 * w]
                        .into_iter()
                        .min_by(|a, b| {
                            (a - r.value.im.abs())
                                .abs()
                                .total_cmp(&(b - r.value.im.abs()).abs())
                        })
                        .unwrap_or(w);
                    assert!(
                        (r.value.im.abs() - want).abs() <= 1e-14 * want,
                        "{den:?}: {r:?} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_double_undamped_root_is_on_the_axis_with_multiplicity_two() {
        let w2 = 3.7f64 * 3.7;
        let q = [1.0, 0.0, w2];
        let got = roots(&mul(&mul(&q, &q), &[1.0, 1.0]));
        let r = got
            .iter()
            .find(|r| r.value.im > 0.0)
            .expect("the upper root");
        assert_eq!(r.multiplicity, 2, "{got:?}");
        assert_eq!(r.value.re, 0.0, "{got:?}");
        assert!((r.value.im - 3.7).abs() < 1e-12, "{got:?}");
    }

    #[test]
    fn resolvable_real_parts_are_kept() {
        // (s - σ)^2 + ω^2: σ = +1e-3 (unstable), -1e-9 (damped) with ω = 3.7 are far
        // outside δ_1 ≈ 1e-14 and must survive.
        for sigma in [1e-3, -1e-9, 1e-9] {
            let den = mul(&[1.0, -2.0 * sigma, sigma * sigma + 3.7 * 3.7], &[1.0, 2.0]);
            let got = roots(&den);
            let r = got.iter().find(|r| r.value.im > 0.0).expect("complex root");
            assert!(
                (r.value.re - sigma).abs() <= 1e-6 * sigma.abs(),
                "{sigma}: {got:?}"
            );
            assert!(root_uncertainty(&den, r.value, 1) < 1e-12);
        }
    }
}
