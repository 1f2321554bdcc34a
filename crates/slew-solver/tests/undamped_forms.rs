//! Undamped modes (ζ = 0) written as num/den, as poles/zeros and as modes (issue 12):
//! the root finder's ±1e-12 real parts must not turn an undamped mode into an
//! "unstable pole" or a 1e23 s time scale. Each system solves to the same command
//! in all three forms, and that command is checked by the independent residue
//! simulation and grid LP of tests/independent. A pole that is truly in the right
//! half-plane stays an error.

mod independent;

use independent::{expand, grid_lp::Bound, Cmd, Plant, Roots};
use num_complex::Complex64 as C;
use slew_model::{Mode, SystemSpec};
use slew_solver::{solve, Limits, Problem, Solution};

const W: f64 = 3.7;

fn hz(w: f64) -> f64 {
    w / (2.0 * std::f64::consts::PI)
}

/// One test system: its exact roots and its modal description.
struct System {
    name: &'static str,
    rigid: usize,
    /// Undamped modes (rad/s) and damped modes (hz, zeta) of the poles.
    undamped: Vec<f64>,
    reals: Vec<f64>,
    zero_modes: Vec<Mode>,
    limits: (f64, f64),
    dy: f64,
}

impl System {
    fn roots(&self) -> (Roots, Roots) {
        let mut poles = Vec::new();
        if self.rigid > 0 {
            poles.push((C::new(0.0, 0.0), self.rigid));
        }
        for &w in &self.undamped {
            poles.push((C::new(0.0, w), 1));
            poles.push((C::new(0.0, -w), 1));
        }
        for &r in &self.reals {
            poles.push((C::new(r, 0.0), 1));
        }
        let mut zeros = Vec::new();
        for m in &self.zero_modes {
            let w = 2.0 * std::f64::consts::PI * m.hz;
            let z = C::new(-m.zeta * w, w * (1.0 - m.zeta * m.zeta).sqrt());
            zeros.push((z, 1));
            zeros.push((z.conj(), 1));
        }
        (poles, zeros)
    }

    fn plant(&self) -> Plant {
        let (p, z) = self.roots();
        Plant::new(p, z, 1.0)
    }

    fn specs(&self) -> [(&'static str, SystemSpec); 3] {
        let (poles, zeros) = self.roots();
        let plant = self.plant();
        let pairs = |r: &[(C, usize)]| -> Vec<[f64; 2]> {
            r.iter()
                .flat_map(|&(v, m)| std::iter::repeat_n([v.re, v.im], m))
                .collect()
        };
        [
            (
                "num/den",
                SystemSpec {
                    num: Some(expand(&zeros, 2.0 * plant.gain)),
                    den: Some(expand(&poles, 2.0)),
                    ..Default::default()
                },
            ),
            (
                "poles/zeros",
                SystemSpec {
                    poles: Some(pairs(&poles)),
                    zeros: Some(pairs(&zeros)),
                    gain: Some(plant.gain),
                    ..Default::default()
                },
            ),
            (
                "modes",
                SystemSpec {
                    modes: Some(
                        self.undamped
                            .iter()
                            .map(|&w| Mode {
                                hz: hz(w),
                                zeta: 0.0,
                            })
                            .collect(),
                    ),
                    zero_modes: Some(self.zero_modes.clone()),
                    real_poles: Some(self.reals.clone()),
                    rigid_body_poles: Some(self.rigid),
                    dc_gain: Some(1.0),
                    ..Default::default()
                },
            ),
        ]
    }

    fn problem(&self, system: SystemSpec) -> Problem {
        Problem::new(
            system,
            Limits::amplitude(self.limits.0, self.limits.1),
            self.dy,
        )
    }
}

fn systems() -> Vec<System> {
    vec![
        System {
            name: "(s²+ω²)(s+2)",
            rigid: 0,
            undamped: vec![W],
            reals: vec![-2.0],
            zero_modes: vec![],
            limits: (-1.0, 1.0),
            dy: 0.5,
        },
        System {
            name: "s²(s²+ω²)(s+1), the issue's example",
            rigid: 2,
            undamped: vec![W],
            reals: vec![-1.0],
            zero_modes: vec![],
            limits: (-1.0, 1.0),
            dy: 1.0,
        },
        System {
            name: "s(s²+ω²), asymmetric limits, negative move",
            rigid: 1,
            undamped: vec![W],
            reals: vec![],
            zero_modes: vec![],
            limits: (-1.0, 2.0),
            dy: -0.5,
        },
        System {
            name: "s(s²+ω²)(s+3) with a zero pair (tail)",
            rigid: 1,
            undamped: vec![W],
            reals: vec![-3.0],
            zero_modes: vec![Mode { hz: 0.4, zeta: 0.2 }],
            limits: (-1.0, 1.0),
            dy: 0.5,
        },
        System {
            name: "(s²+ω²)(s²+(1.7ω)²)(s+0.5)",
            rigid: 0,
            undamped: vec![W, 1.7 * W],
            reals: vec![-0.5],
            zero_modes: vec![],
            limits: (-0.8, 1.2),
            dy: 0.4,
        },
    ]
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn same_command(a: &Solution, b: &Solution) -> bool {
    let coeffs = |s: &Solution| -> Vec<f64> {
        s.tail
            .iter()
            .flat_map(|t| [t.coefficient[0], t.coefficient[1]])
            .collect()
    };
    close(&a.switch_times, &b.switch_times, 1e-9)
        && close(&a.amplitudes, &b.amplitudes, 1e-9)
        && close(&coeffs(a), &coeffs(b), 1e-9)
}

#[test]
fn undamped_modes_solve_alike_in_all_three_forms() {
    for sys in systems() {
        let plant = sys.plant();
        let mut first: Option<Solution> = None;
        for (form, spec) in sys.specs() {
            let p = sys.problem(spec);
            let s = solve(&p).unwrap_or_else(|e| panic!("{} as {form}: {e}", sys.name));
            let cmd = Cmd::from_solution(&s);
            let residual = plant.residual(&cmd, sys.dy);
            assert!(
                residual < 1e-9,
                "{} as {form}: residual {residual:.3e}",
                sys.name
            );
            assert!(plant.peak_ratio(&cmd, sys.limits.0, sys.limits.1) <= 1.0 + 1e-12);
            let (lo, hi) = sys.limits;
            let early =
                plant.grid_lp_defect((lo, hi), sys.dy, 0.999 * s.arrival_time, 200, Bound::Lower);
            let late =
                plant.grid_lp_defect((lo, hi), sys.dy, 1.01 * s.arrival_time, 200, Bound::Upper);
            assert!(
                early.is_some_and(|e| e > 1e-6) && late.is_some_and(|l| l < 1e-7),
                "{} as {form}: grid LP {early:?} / {late:?} around t_n = {}",
                sys.name,
                s.arrival_time
            );
            match &first {
                None => first = Some(s),
                Some(f) => assert!(
                    same_command(f, &s),
                    "{} as {form} differs from num/den:\n{f:?}\n{s:?}",
                    sys.name
                ),
            }
        }
    }
}

/// Thesis 4.3 at zero damping (eqs. 4.23-4.24) written with a rounded ω² as num/den:
/// the closed form switch times.
#[test]
fn thesis_4_3_undamped_from_coefficients_matches_the_closed_form() {
    let w = 2.0 * std::f64::consts::PI;
    let (poles, zeros) = (vec![(C::new(0.0, w), 1), (C::new(0.0, -w), 1)], vec![]);
    // 3ω²/(3s² + 3ω²), coefficients as the test computes them (ω² rounded).
    let plant = Plant::new(poles.clone(), zeros.clone(), 1.0);
    let text = format!(
        "[system]\nnum = {:?}\nden = {:?}\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.5\n",
        expand(&zeros, 3.0 * plant.gain),
        expand(&poles, 3.0)
    );
    let s = solve(&Problem::from_toml_str(&text).expect("problem")).expect("solves");
    let (fmax, fmin, fss) = (1.0f64, -1.0f64, 0.5f64);
    let t1 =
        ((fmin * (fmax - fss) + 0.5 * fss * fss - fmax * fmax) / (fmax * (fmin - fmax))).acos() / w;
    let t2 = ((fmin * (fmax - fss) + 0.5 * fss * fss) / (fmax * (fmin - fss))).acos() / w;
    assert!(close(&s.switch_times, &[0.0, t1, t2], 1e-10), "{s:?}");
}

#[test]
fn a_pole_truly_right_of_the_axis_is_still_unstable() {
    // (s − σ)² + ω² with σ = 1e-3 (and 1e-7), times (s + 2): far outside the
    // coefficient-rounding uncertainty (~1e-14) of the axis test.
    for sigma in [1e-3, 1e-7] {
        let p = C::new(sigma, W);
        let poles = vec![(p, 1), (p.conj(), 1), (C::new(-2.0, 0.0), 1)];
        let plant = Plant::new(poles.clone(), vec![], 1.0);
        let forms = [
            SystemSpec {
                num: Some(vec![plant.gain]),
                den: Some(expand(&poles, 1.0)),
                ..Default::default()
            },
            SystemSpec {
                poles: Some(poles.iter().map(|(v, _)| [v.re, v.im]).collect()),
                dc_gain: Some(1.0),
                ..Default::default()
            },
        ];
        for spec in forms {
            let p = Problem::new(spec, Limits::amplitude(-1.0, 1.0), 0.5);
            let e = solve(&p).expect_err("unstable");
            assert_eq!(e.kind(), "unstable", "{sigma}: {e}");
        }
    }
}
