//! The plant's simulation: one joint's truth model in discrete time ([`PlantSim`], an exact
//! zero-order hold) and its seeded measurement noise ([`Noise`], [`joint_noise_seed`]).

use nalgebra::DVector;
use slew_model::{StateSpace, Zoh};

/// Seeded Gaussian noise (splitmix64 + Box-Muller): reproducible, no allocation.
#[derive(Clone, Debug)]
pub struct Noise {
    state: u64,
    std: f64,
    spare: Option<f64>,
}

impl Noise {
    pub fn new(seed: u64, std: f64) -> Self {
        Noise {
            state: seed,
            std,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// One sample of N(0, std^2) (0 when std = 0).
    pub fn sample(&mut self) -> f64 {
        if self.std == 0.0 {
            return 0.0;
        }
        if let Some(s) = self.spare.take() {
            return s * self.std;
        }
        let u1 = ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let r = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * th.sin());
        r * th.cos() * self.std
    }
}

/// The noise seed of joint `j`: `noise_seed` for joint 0 (a one-joint scenario's noise is what
/// it always was), `noise_seed` XOR `j` times an odd 64-bit constant for the others, so the
/// joints' splitmix64 streams start far apart.
pub fn joint_noise_seed(noise_seed: u64, j: usize) -> u64 {
    noise_seed ^ (j as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
}

/// The plant's model in discrete time.
#[derive(Clone, Debug)]
pub struct PlantSim {
    ss: StateSpace,
    zoh: Zoh,
    x: DVector<f64>,
    u: f64,
}

impl PlantSim {
    /// At rest with output `y0` (input `y0 / dc_gain`; for `y0 = 0` the zero state).
    pub fn new(ss: StateSpace, dt: f64, dc_gain: f64, y0: f64) -> Self {
        let zoh = ss.zoh(dt);
        let n = ss.order();
        let mut p = PlantSim {
            ss,
            zoh,
            x: DVector::zeros(n),
            u: 0.0,
        };
        if !(y0 == 0.0 || dc_gain.is_nan() || dc_gain.abs() <= 1e-12) {
            p.rest_at(y0 / dc_gain);
        }
        p
    }

    /// Put the plant at rest holding input `u`: the equilibrium `x = -A^-1 B u` (the zero
    /// state for `u = 0`, or when `A` is singular, a rigid-body mode: then only the input is
    /// set).
    pub fn rest_at(&mut self, u: f64) {
        let n = self.ss.order();
        self.x = if u == 0.0 {
            DVector::zeros(n)
        } else {
            self.ss
                .a
                .clone()
                .lu()
                .solve(&(&self.ss.b * -u))
                .unwrap_or_else(|| DVector::zeros(n))
        };
        self.u = u;
    }

    /// Advance one period holding the current input.
    pub fn advance(&mut self) {
        self.zoh.step(&mut self.x, self.u);
    }

    /// Hold `u` from now on.
    pub fn set_input(&mut self, u: f64) {
        self.u = u;
    }

    pub fn input(&self) -> f64 {
        self.u
    }

    /// y = C x + D u.
    pub fn position(&self) -> f64 {
        self.ss.output(&self.x, self.u)
    }

    /// d/dt (C x).
    pub fn velocity(&self) -> f64 {
        self.ss.output_rate(&self.x, self.u)
    }
}
