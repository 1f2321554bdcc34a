//! Identification on data from plants with known modes (issue 11): simulated with
//! `slew-model`'s realisation and exact discretisation (not the fit's own regressors), with
//! slew's plant convention (the position at `t_k` is that before setpoint `k` acts), driven by
//! steps and a bang-bang pulse train like the demo's commands, with seeded Gaussian noise.
//! Asserted: the order, frequency within 1 %, damping within 25 %, DC gain within 2 %, the
//! reported standard errors cover the truth (within 3 standard errors) in most seeds, and a
//! recording of the real bus (the shipped demo) gives the MACE modes of Table 7.1.

use slew_identify::{identify, FitOptions, ProblemBase, Samples};
use slew_model::{Model, SystemSpec};

const DT: f64 = 0.002;

/// The setpoints: 12 s of steps and a bang-bang pulse train (rad).
fn input() -> Vec<f64> {
    (0..6000)
        .map(|k| {
            let t = k as f64 * DT;
            let mut u = 0.0;
            if t >= 0.5 {
                u += 0.017;
            }
            // a pulse train at 4 s: +-0.035 for 0.06 s each, five switches
            for (i, a) in [0.035, -0.07, 0.07, -0.07, 0.035].iter().enumerate() {
                if t >= 4.0 + 0.06 * i as f64 {
                    u += a;
                }
            }
            if t >= 8.0 {
                u -= 0.009;
            }
            u
        })
        .collect()
}

/// Seeded standard normal numbers (64-bit LCG, Box-Muller).
fn gaussian(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    move || {
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (next(), next());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

/// The plant's measured positions for `u` (at rest at 0), noise `sigma`.
fn measure(m: &Model, u: &[f64], sigma: f64, seed: u64) -> Vec<f64> {
    let ss = m.realize();
    let zoh = ss.zoh(DT);
    let mut x = nalgebra::DVector::zeros(ss.order());
    let mut noise = gaussian(seed);
    let mut prev = 0.0;
    u.iter()
        .map(|&uk| {
            let y = ss.output(&x, prev) + sigma * noise();
            zoh.step(&mut x, uk);
            prev = uk;
            y
        })
        .collect()
}

fn model(text: &str) -> Model {
    toml::from_str::<SystemSpec>(text)
        .unwrap()
        .to_model()
        .unwrap()
}

/// `(hz, zeta)` of the truth.
type Truth = [(f64, f64)];

/// Mode `m` within `f_tol` (relative) of the truth's frequency and 25 % of its damping.
fn assert_near(m: &slew_identify::IdentifiedMode, (hz, zeta): (f64, f64), f_tol: f64, what: &str) {
    assert!(
        (m.hz / hz - 1.0).abs() < f_tol,
        "{what}: {} Hz vs {hz}",
        m.hz
    );
    assert!(
        (m.zeta / zeta - 1.0).abs() < 0.25,
        "{what}: zeta {} vs {zeta}",
        m.zeta
    );
}

/// Identify seeds 1..=5; assert the tolerances; the number of seeds whose standard errors
/// cover the truth of every mode's frequency and damping within 3 SE.
fn check(text: &str, truth: &Truth, dc: f64, sigma: f64, modes: Option<usize>) -> usize {
    let m = model(text);
    let u = input();
    let mut covered = 0;
    for seed in 1..=5 {
        let y = measure(&m, &u, sigma, seed);
        let s = Samples::new(DT, u.clone(), y).unwrap();
        let o = FitOptions {
            modes,
            ..Default::default()
        };
        let id = identify(&s, &o, &ProblemBase::FromData).unwrap();
        eprintln!("seed {seed}:\n{}", id.to_text());
        assert_eq!(id.modes.len(), truth.len(), "seed {seed}: the order");
        let mut all = true;
        for (m, &(hz, zeta)) in id.modes.iter().zip(truth) {
            assert_near(m, (hz, zeta), 0.01, &format!("seed {seed}"));
            let within = |est: f64, se: Option<f64>, t: f64| {
                se.is_some_and(|se| (est - t).abs() <= 3.0 * se)
            };
            all &= within(m.hz, m.hz_se, hz) && within(m.zeta, m.zeta_se, zeta);
        }
        assert!(
            (id.dc_gain / dc - 1.0).abs() < 0.02,
            "seed {seed}: DC {}",
            id.dc_gain
        );
        // the noise is what is left
        assert!(
            (0.8..1.25).contains(&(id.residual_rms / sigma)),
            "seed {seed}: residual {} vs noise {sigma}",
            id.residual_rms
        );
        // the problem file is one slew solve accepts, with the identified system
        let p = slew_solver::Problem::from_toml_str(id.problem_toml.as_deref().unwrap()).unwrap();
        let back = p.system.to_model().unwrap();
        assert!((back.dc_gain() / id.dc_gain - 1.0).abs() < 1e-9);
        covered += usize::from(all);
    }
    covered
}

#[test]
fn two_modes_without_zeros_are_found_with_their_order_and_structure() {
    let text = "modes = [{ hz = 1.2, zeta = 0.03 }, { hz = 4.5, zeta = 0.1 }]\ndc_gain = 1.5";
    let covered = check(text, &[(1.2, 0.03), (4.5, 0.1)], 1.5, 2e-6, None);
    assert!(
        covered >= 3,
        "standard errors cover the truth in {covered} of 5 seeds"
    );
    // and the structure: no zeros
    let m = model(text);
    let u = input();
    let s = Samples::new(DT, u.clone(), measure(&m, &u, 2e-6, 9)).unwrap();
    let id = identify(&s, &FitOptions::default(), &ProblemBase::FromData).unwrap();
    assert!(
        id.zeros.is_empty(),
        "all-pole data need no zeros: {:?}",
        id.zeros
    );
}

#[test]
fn the_four_mace_modes_with_zeros_are_found() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace_zeros.toml"
    ))
    .unwrap();
    let system = text
        .split("[system]")
        .nth(1)
        .and_then(|s| s.split("\n[").next())
        .unwrap();
    let truth = [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46), (7.43, 0.03)];
    let covered = check(system, &truth, 1.0, 2e-6, Some(4));
    assert!(
        covered >= 3,
        "standard errors cover the truth in {covered} of 5 seeds"
    );
}

/// The plant of `config/mace-unmodelled.toml`: Table 7.1 and three modes above it.
fn unmodelled_plant() -> String {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace-unmodelled.toml"
    ))
    .unwrap();
    text.split("[plant.truth]")
        .nth(1)
        .and_then(|s| s.split("\n[").next())
        .unwrap()
        .to_string()
}

#[test]
fn a_plant_with_more_modes_than_the_fit_gives_its_four_lower_modes() {
    let m = model(&unmodelled_plant());
    assert_eq!(m.poles.len(), 14, "seven pole pairs");
    let u = input();
    let table_7_1 = [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46), (7.43, 0.03)];
    for seed in 1..=2 {
        let s = Samples::new(DT, u.clone(), measure(&m, &u, 2e-6, seed)).unwrap();
        // four modes asked for in the band the design model covers (below 9 Hz): the lower
        // four, the higher ones left in the residual
        let o = FitOptions {
            modes: Some(4),
            band_hz: Some((0.5, 9.0)),
            ..Default::default()
        };
        let id = identify(&s, &o, &ProblemBase::FromData).unwrap();
        eprintln!("seed {seed}, 4 modes:\n{}", id.to_text());
        // the reduced fit: the lightly damped modes (those a command must cancel) within 1 %,
        // the heavily damped pair at 3.86 / 4.03 Hz (zeta 0.22 / 0.46) within 3 %: what
        // leaving three modes out of the fit costs
        for (m, &(hz, zeta)) in id.modes.iter().zip(&table_7_1) {
            let tol = if zeta < 0.1 { 0.01 } else { 0.03 };
            assert_near(m, (hz, zeta), tol, &format!("seed {seed}"));
        }
        assert!(
            (id.dc_gain - 1.0).abs() < 0.02,
            "seed {seed}: DC {}",
            id.dc_gain
        );
        // the order by BIC sees more than four modes in the data
        let all = FitOptions {
            max_modes: 8,
            ..Default::default()
        };
        let free = identify(&s, &all, &ProblemBase::FromData).unwrap();
        eprintln!("seed {seed}, by BIC:\n{}", free.to_text());
        assert!(
            free.modes.len() > 4,
            "seed {seed}: BIC chose {} modes on a plant of seven",
            free.modes.len()
        );
        assert!(free.residual_rms <= id.residual_rms, "seed {seed}");
        // and with the order free, Table 7.1's modes within 1 % / 25 %
        for &(hz, zeta) in &table_7_1 {
            let m = free
                .modes
                .iter()
                .min_by(|a, b| (a.hz - hz).abs().total_cmp(&(b.hz - hz).abs()))
                .unwrap();
            assert_near(m, (hz, zeta), 0.01, &format!("seed {seed}, free"));
        }
    }
}

#[test]
fn bad_data_gets_a_clear_error() {
    let u = input();
    let y = vec![0.0; u.len()];
    let err = |u: Vec<f64>, y: Vec<f64>| Samples::new(DT, u, y).unwrap_err().to_string();
    assert!(err(vec![0.3; 500], vec![0.0; 500]).contains("constant"));
    assert!(err(u[..50].to_vec(), y[..50].to_vec()).contains("too short"));
    let mut nan = y.clone();
    nan[77] = f64::NAN;
    assert!(err(u.clone(), nan).contains("position 77 is NaN"));
    assert!(err(u.clone(), y[..10].to_vec()).contains("setpoints but"));
}

#[test]
fn the_shipped_demo_recording_gives_the_mace_modes_of_table_7_1() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../recordings/mace-demo-full.mcap"
    );
    let rec = slew_recording::read::Recording::read(std::path::Path::new(path)).unwrap();
    let data = |window| slew_identify::DataOptions {
        joint: Some(0),
        window,
        ..Default::default()
    };
    // the plays (the plant = Table 7.1, no noise), before the live segment
    let s = slew_identify::from_recording(&rec, &data(Some((0.0, 33.0)))).unwrap();
    assert_eq!(s.joint_name.as_deref(), Some("primary_gimbal_elevation"));
    let id = identify(&s, &FitOptions::default(), &ProblemBase::FromData).unwrap();
    eprintln!("{}", id.to_text());
    let truth = [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46), (7.43, 0.03)];
    assert_eq!(id.modes.len(), 4, "the order by BIC");
    for (m, (hz, zeta)) in id.modes.iter().zip(truth) {
        assert!(
            (m.hz / hz - 1.0).abs() < 1e-6 && (m.zeta / zeta - 1.0).abs() < 1e-6,
            "{m:?}"
        );
    }
    assert!((id.dc_gain - 1.0).abs() < 1e-9);
    // Table 7.1's zeros: 1.6 Hz zeta 0.05, 4.52 / 0.14, 7.39 / 0.04, 11.8 / 0.04
    let mut zero_hz: Vec<f64> = id
        .zeros
        .iter()
        .filter(|z| z[1] > 0.0)
        .map(|z| z[0].hypot(z[1]) / (2.0 * std::f64::consts::PI))
        .collect();
    zero_hz.sort_by(f64::total_cmp);
    for (z, want) in zero_hz.iter().zip([1.6, 4.52, 7.39, 11.8]) {
        assert!((z / want - 1.0).abs() < 1e-4, "zero at {z} Hz vs {want}");
    }
    // a window without a move, and one too short, are refused with the reason
    let e = slew_identify::from_recording(&rec, &data(Some((0.0, 0.3)))).unwrap_err();
    assert!(
        e.to_string().contains("too short") || e.to_string().contains("constant"),
        "{e}"
    );
    let e = slew_identify::from_recording(&rec, &data(Some((40.0, 43.0)))).unwrap_err();
    assert!(e.to_string().contains("constant"), "{e}");
    let e = slew_identify::from_recording(
        &rec,
        &slew_identify::DataOptions {
            joint: Some(7),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("joint 7: the setpoints have 2 joints"),
        "{e}"
    );
}
