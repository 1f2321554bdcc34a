use super::*;

/// max x0 + x1 s.t. x0 − x1 − s = 0 (s ∈ [−1, 1]), 0 <= x <= 2: x0 = 2, x1 = 2 ... and
/// with a second row x0 + x1 − t = 0, t <= 3: x0 + x1 = 3 at the optimum.
#[test]
fn a_small_lp_and_its_multipliers() {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(2, 4, &[
        1.0, -1.0, -1.0, 0.0,
        1.0, 1.0, 0.0, -1.0,
    ]);
    let inf = f64::INFINITY;
    let v = maximize(
        &a,
        &[1.0, 1.0, 0.0, 0.0],
        &[0.0, 0.0, -1.0, -inf],
        &[2.0, 2.0, 1.0, 3.0],
        None,
    )
    .unwrap();
    assert!((v.objective - 3.0).abs() < 1e-12, "{v:?}");
    assert!((v.x[0] + v.x[1] - 3.0).abs() < 1e-12 && (v.x[0] - v.x[1]).abs() <= 1.0 + 1e-12);
    // t at its upper bound 3 with multiplier 1 (one more unit of t, one more of the objective)
    assert!(
        (v.x[3] - 3.0).abs() < 1e-12 && (v.reduced[3] - 1.0).abs() < 1e-12,
        "{v:?}"
    );
}

#[test]
fn gauss_jordan_inverts() {
    let b = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 0.5, 0.0, 3.0, 1.0, 4.0]);
    let inv = invert(b.clone()).unwrap();
    assert!((&b * inv - DMatrix::<f64>::identity(3, 3)).amax() < 1e-14);
    assert!(invert(DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0])).is_none());
}

/// max x1 − x0 with x0 + x1 + x2 = x3 <= 1.5, 0 <= x0..x2 <= 1: x1 = 1, x0 = 0; a
/// warm start from it on a perturbed problem gives what a cold start gives; an
/// unbounded problem and bounds that exclude 0 are errors.
#[test]
fn warm_starts_agree_and_bad_problems_are_errors() {
    let a = DMatrix::from_row_slice(1, 4, &[1.0, 1.0, 1.0, -1.0]);
    let (lo, hi) = ([0.0; 4], [1.0, 1.0, 1.0, 1.5]);
    let v = maximize(&a, &[-1.0, 1.0, 0.0, 0.0], &lo, &hi, None).unwrap();
    assert!((v.objective - 1.0).abs() < 1e-12, "{v:?}");
    let a2 = DMatrix::from_row_slice(1, 4, &[1.0, 0.9, 1.0, -1.0]);
    let c2 = [-1.0, 1.0, 0.2, 0.0];
    let cold = maximize(&a2, &c2, &lo, &hi, None).unwrap();
    let warm = maximize(&a2, &c2, &lo, &hi, Some(&v)).unwrap();
    assert!(
        (cold.objective - warm.objective).abs() < 1e-12,
        "{cold:?} {warm:?}"
    );
    assert!((cold.objective - 1.12).abs() < 1e-12, "{cold:?}");
    let a = DMatrix::from_row_slice(1, 2, &[1.0, -1.0]);
    let inf = f64::INFINITY;
    assert!(matches!(
        maximize(&a, &[1.0, 0.0], &[0.0, 0.0], &[inf, inf], None),
        Err(LpError::NotSolved(SolverStatus::DualInfeasible))
    ));
    assert!(matches!(
        maximize(&a, &[1.0, 0.0], &[1.0, 0.0], &[inf, inf], None),
        Err(LpError::Refused(_))
    ));
}
