//! The command of eq. 3.1 of the thesis as the playback evaluates and samples it.
//!
//! $$u(t) = \sum_{j=0}^{n} a_j\,1(t - t_j) + 1(t - t_n) \sum_k c_k \frac{\tau^{p_k}}{p_k!} e^{z_k \tau},
//! \quad \tau = t - t_n$$
//!
//! (complex tail terms come in conjugate pairs, so the sum is real). The playback holds each
//! setpoint for one period `dt` (the plant is a zero-order hold at the servo rate), so the
//! setpoint of tick `k` is chosen from `u` on `[k dt, (k+1) dt)` by a [`Sampling`] rule. The
//! default, [`Sampling::Area`], holds the mean of `u` over the period: the held signal has the
//! same integral as the command on every period, so a switch that falls between samples is
//! spread over the period that contains it instead of being moved to a sample instant.

use num_complex::Complex64;

use crate::config::Sampling;
use slew_msgs::Solution;

/// A tail term `c tau^p / p! exp(z tau)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TailTerm {
    pub zero: Complex64,
    pub coefficient: Complex64,
    pub power: u32,
}

/// A command received from the bus, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandProfile {
    /// Switch times `t_0 = 0 .. t_n`, non-decreasing, finite.
    pub switch_times: Vec<f64>,
    /// Step `a_j` at `switch_times[j]`.
    pub amplitudes: Vec<f64>,
    pub tail: Vec<TailTerm>,
    /// Arrival time `t_n` (the move's nominal end).
    pub arrival_time: f64,
}

/// Why a command from the bus cannot be played.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error("switch_times has {times} entries but amplitudes has {amps}")]
    LengthMismatch { times: usize, amps: usize },
    #[error("the tail arrays have different lengths")]
    TailLengthMismatch,
    #[error("the command has no switch")]
    Empty,
    #[error("a value of the command is not finite")]
    NotFinite,
    #[error("switch times must start at 0 and not decrease")]
    Unordered,
    #[error("a tail term does not decay (Re zero = {0} >= 0)")]
    TailNotDecaying(f64),
    #[error("tail power {0} is too large (at most 16)")]
    TailPower(u32),
    #[error("the command lasts {0} s (at most 3600 s)")]
    TooLong(f64),
    #[error("the command has {0} switches or tail terms (at most 4096 / 256)")]
    TooMany(usize),
}

impl CommandProfile {
    /// Validate a `slew_interfaces/msg/Solution`: peer input, so nothing here may panic.
    pub fn from_msg(s: &Solution) -> Result<CommandProfile, CommandError> {
        if s.switch_times.len() != s.amplitudes.len() {
            return Err(CommandError::LengthMismatch {
                times: s.switch_times.len(),
                amps: s.amplitudes.len(),
            });
        }
        if s.switch_times.is_empty() {
            return Err(CommandError::Empty);
        }
        // bounded work per 2 ms tick
        if s.switch_times.len() > 4096 {
            return Err(CommandError::TooMany(s.switch_times.len()));
        }
        if s.tail_zeros_re.len() > 256 {
            return Err(CommandError::TooMany(s.tail_zeros_re.len()));
        }
        let n = s.tail_zeros_re.len();
        if [
            s.tail_zeros_im.len(),
            s.tail_coefficients_re.len(),
            s.tail_coefficients_im.len(),
            s.tail_powers.len(),
        ]
        .iter()
        .any(|l| *l != n)
        {
            return Err(CommandError::TailLengthMismatch);
        }
        let all = s
            .switch_times
            .iter()
            .chain(&s.amplitudes)
            .chain(&s.tail_zeros_re)
            .chain(&s.tail_zeros_im)
            .chain(&s.tail_coefficients_re)
            .chain(&s.tail_coefficients_im);
        if all.clone().any(|v| !v.is_finite()) {
            return Err(CommandError::NotFinite);
        }
        if s.switch_times[0].abs() > 1e-12 || s.switch_times.windows(2).any(|w| w[1] < w[0]) {
            return Err(CommandError::Unordered);
        }
        let t_n = *s.switch_times.last().unwrap_or(&0.0);
        if t_n > 3600.0 {
            return Err(CommandError::TooLong(t_n));
        }
        let mut tail = Vec::with_capacity(n);
        for i in 0..n {
            if s.tail_zeros_re[i] >= 0.0 {
                return Err(CommandError::TailNotDecaying(s.tail_zeros_re[i]));
            }
            if s.tail_powers[i] > 16 {
                return Err(CommandError::TailPower(s.tail_powers[i]));
            }
            tail.push(TailTerm {
                zero: Complex64::new(s.tail_zeros_re[i], s.tail_zeros_im[i]),
                coefficient: Complex64::new(s.tail_coefficients_re[i], s.tail_coefficients_im[i]),
                power: s.tail_powers[i],
            });
        }
        Ok(CommandProfile {
            switch_times: s.switch_times.clone(),
            amplitudes: s.amplitudes.clone(),
            tail,
            arrival_time: t_n,
        })
    }

    /// `u(t)` of eq. 3.1 (0 before `t = 0`; steps take effect at their switch time).
    pub fn value_at(&self, t: f64) -> f64 {
        let mut u = 0.0;
        for (tj, aj) in self.switch_times.iter().zip(&self.amplitudes) {
            if t >= *tj {
                u += aj;
            }
        }
        if t >= self.arrival_time {
            u += self.tail_at(t - self.arrival_time);
        }
        u
    }

    /// The tail at `tau = t - t_n >= 0`.
    pub fn tail_at(&self, tau: f64) -> f64 {
        let mut s = Complex64::new(0.0, 0.0);
        for term in &self.tail {
            let mut f = 1.0;
            for k in 1..=term.power {
                f *= tau / f64::from(k);
            }
            s += term.coefficient * f * (term.zero * tau).exp();
        }
        s.re
    }

    /// The mean of `u` over `[a, b)` (`b > a`): exact on the pulse train, 8-point
    /// Gauss-Legendre on the (smooth) tail.
    pub fn mean_over(&self, a: f64, b: f64) -> f64 {
        let len = b - a;
        if len <= 0.0 {
            return self.value_at(a);
        }
        let mut area = 0.0;
        // pulse train: each step a_j contributes a_j * (time it is on within [a, b))
        for (tj, aj) in self.switch_times.iter().zip(&self.amplitudes) {
            area += aj * (b - tj.max(a)).clamp(0.0, len);
        }
        // tail on [max(a, t_n), b)
        let lo = a.max(self.arrival_time);
        if !self.tail.is_empty() && b > lo {
            let (h, m) = ((b - lo) / 2.0, (b + lo) / 2.0);
            let mut s = 0.0;
            for (x, w) in GL8 {
                s += w * self.tail_at(m + h * x - self.arrival_time);
            }
            area += h * s;
        }
        area / len
    }

    /// The setpoint of tick `k` (held on `[k dt, (k+1) dt)`).
    pub fn setpoint(&self, k: u64, dt: f64, sampling: Sampling) -> f64 {
        let t0 = k as f64 * dt;
        match sampling {
            Sampling::Area => self.mean_over(t0, t0 + dt),
            Sampling::Midpoint => self.value_at(t0 + dt / 2.0),
            Sampling::Start => self.value_at(t0),
        }
    }

    /// The tail's envelope `sum_k |c_k| tau^p_k / p_k! e^{Re(z_k) tau}` (an upper bound of
    /// `|tail(tau)|`).
    pub fn tail_envelope(&self, tau: f64) -> f64 {
        let mut s = 0.0;
        for term in &self.tail {
            let mut f = 1.0;
            for k in 1..=term.power {
                f *= tau / f64::from(k);
            }
            s += term.coefficient.norm() * f * (term.zero.re * tau).exp();
        }
        s
    }

    /// The first `tau` (on a 10 ms grid, at most `cap_s`) after which the tail envelope stays
    /// below `tol`: how long the tail must be played so that stopping the stream (the plant then
    /// holds the last setpoint) truncates less than `tol`. 0 without a tail.
    pub fn tail_settle_time(&self, tol: f64, cap_s: f64) -> f64 {
        if self.tail.is_empty() {
            return 0.0;
        }
        let step = 0.01;
        let n = (cap_s / step).ceil() as usize;
        let mut last_above = None;
        for i in 0..=n {
            let tau = i as f64 * step;
            if self.tail_envelope(tau) > tol {
                last_above = Some(tau);
            }
        }
        match last_above {
            None => 0.0,
            Some(t) => (t + step).min(cap_s),
        }
    }

    /// A plain step of height `u_final` (the "step" command kind).
    pub fn step(u_final: f64) -> CommandProfile {
        CommandProfile {
            switch_times: vec![0.0],
            amplitudes: vec![u_final],
            tail: Vec::new(),
            arrival_time: 0.0,
        }
    }
}

/// Nodes and weights of 8-point Gauss-Legendre quadrature on [-1, 1].
#[allow(clippy::excessive_precision)]
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329_0, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362_0),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362_0),
    (0.525_532_409_916_329_0, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn bang_bang() -> Solution {
        Solution {
            switch_times: vec![0.0, 0.0031, 0.005],
            amplitudes: vec![1.0, -2.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn area_sampling_preserves_the_integral() {
        let c = CommandProfile::from_msg(&bang_bang()).unwrap();
        let dt = 0.002;
        let total: f64 = (0..5).map(|k| c.setpoint(k, dt, Sampling::Area) * dt).sum();
        // integral of u = 0.0031 - (0.005 - 0.0031) = 0.0012
        assert!((total - 0.0012).abs() < 1e-15, "{total}");
        assert!((c.setpoint(1, dt, Sampling::Area) - (1.0 * 0.0011 - 0.0009) / dt).abs() < 1e-12);
        assert_eq!(c.setpoint(1, dt, Sampling::Start), 1.0);
    }

    #[test]
    fn tail_mean_matches_closed_form() {
        // tail c e^{z tau} + conj, on [t_n, t_n + dt)
        let z = Complex64::new(-0.5, 10.0);
        let cf = Complex64::new(0.3, -0.1);
        let s = Solution {
            switch_times: vec![0.0, 0.1],
            amplitudes: vec![1.0, -1.0],
            tail_zeros_re: vec![z.re, z.re],
            tail_zeros_im: vec![z.im, -z.im],
            tail_coefficients_re: vec![cf.re, cf.re],
            tail_coefficients_im: vec![cf.im, -cf.im],
            tail_powers: vec![0, 0],
            ..Default::default()
        };
        let c = CommandProfile::from_msg(&s).unwrap();
        let (a, b) = (0.1, 0.102);
        let exact = 2.0 * (cf * ((z * (b - 0.1)).exp() - 1.0) / z).re / (b - a);
        assert!((c.mean_over(a, b) - exact).abs() < 1e-14);
        assert!((c.value_at(0.1) - 2.0 * cf.re).abs() < 1e-15);
    }

    #[test]
    fn tail_settle_time_bounds_the_tail() {
        let s = Solution {
            switch_times: vec![0.0, 0.1],
            amplitudes: vec![1.0, -1.0],
            tail_zeros_re: vec![-1.0],
            tail_zeros_im: vec![0.0],
            tail_coefficients_re: vec![0.5],
            tail_coefficients_im: vec![0.0],
            tail_powers: vec![0],
            ..Default::default()
        };
        let c = CommandProfile::from_msg(&s).unwrap();
        // 0.5 e^{-tau} < 1e-3  <=>  tau > ln 500 = 6.21
        let t = c.tail_settle_time(1e-3, 30.0);
        assert!((t - 6.22).abs() < 0.02, "{t}");
        assert_eq!(c.tail_settle_time(1e-3, 2.0), 2.0);
        assert_eq!(CommandProfile::step(1.0).tail_settle_time(1e-3, 30.0), 0.0);
    }

    #[test]
    fn bad_commands_are_rejected() {
        let mut s = bang_bang();
        s.amplitudes.pop();
        assert!(matches!(
            CommandProfile::from_msg(&s),
            Err(CommandError::LengthMismatch { .. })
        ));
        let mut s = bang_bang();
        s.switch_times[1] = f64::NAN;
        assert_eq!(CommandProfile::from_msg(&s), Err(CommandError::NotFinite));
        let mut s = bang_bang();
        s.switch_times.swap(1, 2);
        assert_eq!(CommandProfile::from_msg(&s), Err(CommandError::Unordered));
        let mut s = bang_bang();
        s.tail_zeros_re = vec![0.1];
        assert_eq!(
            CommandProfile::from_msg(&s),
            Err(CommandError::TailLengthMismatch)
        );
        assert_eq!(
            CommandProfile::from_msg(&Solution::default()),
            Err(CommandError::Empty)
        );
        let s = Solution {
            switch_times: (0..5000).map(f64::from).collect(),
            amplitudes: vec![0.0; 5000],
            ..Default::default()
        };
        assert_eq!(
            CommandProfile::from_msg(&s),
            Err(CommandError::TooMany(5000))
        );
    }

    proptest::proptest! {
        #[test]
        fn area_sum_equals_integral(t1 in 0.0f64..0.05, t2 in 0.0f64..0.05) {
            let (t1, t2) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
            let s = Solution { switch_times: vec![0.0, t1, t2], amplitudes: vec![1.0, -2.0, 1.0], ..Default::default() };
            let c = CommandProfile::from_msg(&s).unwrap();
            let dt = 0.002;
            let total: f64 = (0..30).map(|k| c.setpoint(k, dt, Sampling::Area) * dt).sum();
            let exact = t1 - (t2 - t1);
            proptest::prop_assert!((total - exact).abs() < 1e-13);
        }
    }
}
