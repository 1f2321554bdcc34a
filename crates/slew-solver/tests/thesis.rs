//! The worked examples of chapter 4 with their analytic or published answers.

use slew_solver::{solve, PmpStatus, Problem, Solution};

fn run(system: &str, u: (f64, f64), dy: f64, design: &str) -> Solution {
    let text = format!(
        "[system]\n{system}\n[limits]\nu_min = {}\nu_max = {}\n[move]\ndy = {dy}\n{design}",
        u.0, u.1
    );
    let p = Problem::from_toml_str(&text).unwrap();
    match solve(&p) {
        Ok(s) => s,
        Err(e) => panic!("{system}: {e}"),
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn ex_4_1_rigid_body_pole() {
    let s = run("num = [1.0]\nden = [1.0, 0.0]", (-1.0, 1.0), 0.5, "");
    assert_eq!(s.switch_times.len(), 2, "{s:?}");
    assert!(close(s.arrival_time, 0.5, 1e-12), "{s:?}");
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
}

#[test]
fn ex_4_2_real_pole() {
    let s = run("num = [1.0]\nden = [1.0, 1.0]", (-1.0, 1.0), 0.5, "");
    assert!(close(s.arrival_time, 2f64.ln(), 1e-12), "{s:?}");
    assert!(close(s.final_value, 0.5, 1e-15));
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
}

#[test]
fn ex_4_3_complex_poles() {
    let w = 2.0 * std::f64::consts::PI;
    // zeta = 0.1, k = 1: m = 1/w², b = 2 ζ sqrt(k m)
    let (m, b) = (1.0 / (w * w), 2.0 * 0.1 / w);
    let s = run(
        &format!("num = [1.0]\nden = [{m}, {b}, 1.0]"),
        (-1.0, 1.0),
        0.5,
        "",
    );
    assert!(close(s.arrival_time, 0.21247, 5e-6), "{s:?}");
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
    // zero damping: eqs. 4.23-4.24
    let s0 = run(
        &format!("num = [1.0]\nden = [{m}, 0.0, 1.0]"),
        (-1.0, 1.0),
        0.5,
        "",
    );
    let (fmax, fmin, fss) = (1.0f64, -1.0f64, 0.5f64);
    let t1 =
        ((fmin * (fmax - fss) + 0.5 * fss * fss - fmax * fmax) / (fmax * (fmin - fmax))).acos() / w;
    let t2 = ((fmin * (fmax - fss) + 0.5 * fss * fss) / (fmax * (fmin - fss))).acos() / w;
    assert!(
        close(s0.switch_times[1], t1, 1e-10),
        "{:?} vs {t1} {t2}",
        s0.switch_times
    );
    assert!(
        close(s0.arrival_time, t2, 1e-10),
        "{:?} vs {t2}",
        s0.switch_times
    );
}

#[test]
fn ex_4_4_one_zero_two_rigid_body_poles() {
    let s = run(
        "num = [1.0, 2.0]\nden = [1.0, 0.0, 0.0]",
        (-1.0, 1.0),
        1.0,
        "",
    );
    assert_eq!(s.switch_times.len(), 3, "{s:?}");
    assert!(close(s.switch_times[1], 0.61237, 5e-6), "{s:?}");
    assert!(close(s.arrival_time, 0.72474, 5e-6), "{s:?}");
    assert!(close(s.tail[0].coefficient[0], -1.0, 1e-9), "{s:?}");
}

#[test]
fn ex_4_5_spring_mass() {
    let sys = "num = [2.0, 0.8, 2.0]\nden = [2.0, 4.4, 6.8, 2.0, 0.0]";
    let s = run(sys, (-1.0, 1.0), 0.5, "");
    assert_eq!(s.switch_times.len(), 3, "{s:?}");
    assert!(close(s.arrival_time, 1.72924, 5e-5), "{s:?}");
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
    let s = run(sys, (-1.0, 1.0), 0.5, "[design]\nzeros = \"ignore\"");
    assert_eq!(s.switch_times.len(), 5, "{s:?}");
    assert!(close(s.arrival_time, 3.84197, 5e-5), "{s:?}");
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
}

/// Envelope of eq. 5.7 at t_f: Σ over the tail's exponentials of |c|·e^{Re z t_f}
/// (each conjugate pair counted twice, as its two terms are listed).
fn envelope(s: &Solution, tf: f64) -> f64 {
    s.tail
        .iter()
        .map(|t| t.coefficient[0].hypot(t.coefficient[1]) * (t.zero[0] * tf).exp())
        .sum()
}

#[test]
fn ch5_2_tail_length_limited_spring_mass() {
    let sys = "num = [2.0, 0.8, 2.0]\nden = [2.0, 4.4, 6.8, 2.0, 0.0]";
    let optimal = run(sys, (-1.0, 1.0), 0.5, "");
    let free_env = envelope(&optimal, 12.0);
    let mut last = optimal.arrival_time;
    for tf in [12.0, 6.0] {
        let s = run(
            sys,
            (-1.0, 1.0),
            0.5,
            &format!("[design]\ntail_settle = {{ time = {tf}, fraction = 0.05 }}"),
        );
        // Fig. 5.9: the limited tails cost time and add switches (two more at 12 s).
        assert!(s.arrival_time > last, "{tf}: {} <= {last}", s.arrival_time);
        assert_eq!(
            s.switch_times.len(),
            optimal.switch_times.len() + 2,
            "{tf}: {s:?}"
        );
        assert!(
            envelope(&s, tf) <= 0.05 * (1.0 + 1e-9),
            "{tf}: envelope {}",
            envelope(&s, tf)
        );
        assert_eq!(s.verification.pmp, PmpStatus::Optimal);
        last = s.arrival_time;
    }
    assert!(free_env > 0.05, "the unconstrained tail must violate the 12 s bound for the test to mean anything ({free_env})");
    // Without a tail at all: the zeros-ignored command of 4.5.
    let none = run(sys, (-1.0, 1.0), 0.5, "[design]\nzeros = \"ignore\"");
    assert!(none.arrival_time > last);
}

/// 5.3: the positive staircase of one damped mode is the ZV shaper
/// (impulses 1/(1+K), K/(1+K) at 0 and half the damped period, K = e^{−ζπ/√(1−ζ²)}).
#[test]
fn ch5_3_positive_staircase_is_the_zv_shaper_for_one_mode() {
    let (hz, zeta) = (1.3f64, 0.08f64);
    let s = run(
        &format!("modes = [{{ hz = {hz}, zeta = {zeta} }}]"),
        (-1.0, 1.0),
        0.6,
        "[design]\nstaircase = true",
    );
    let wd = 2.0 * std::f64::consts::PI * hz * (1.0 - zeta * zeta).sqrt();
    let k = (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    assert_eq!(s.switch_times.len(), 2, "{s:?}");
    assert!(
        close(s.arrival_time, std::f64::consts::PI / wd, 1e-10),
        "{s:?}"
    );
    assert!(close(s.amplitudes[0], 0.6 / (1.0 + k), 1e-10), "{s:?}");
    assert!(close(s.amplitudes[1], 0.6 * k / (1.0 + k), 1e-10), "{s:?}");
    assert_eq!(s.verification.pmp, PmpStatus::NotApplicable);
    // Rigid-body systems cannot have a staircase of one sign.
    let text = "[system]\nnum = [1.0]\nden = [1.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n[design]\nstaircase = true\n";
    let e = solve(&Problem::from_toml_str(text).unwrap()).unwrap_err();
    assert_eq!(e.kind(), "design");
}
