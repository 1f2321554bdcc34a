//! A command received from a peer (the bus), checked before it is played: nothing here may
//! panic, and the work a command can ask per setpoint is bounded.

use crate::{Command, PolyPiece, Step, TailTerm};

/// Most switches a received command may have (bounded work per 2 ms tick).
pub const MAX_SWITCHES: usize = 4096;
/// Most tail terms a received command may have.
pub const MAX_TAIL_TERMS: usize = 256;
/// Highest power of τ in a received tail term.
pub const MAX_TAIL_POWER: u32 = 16;
/// Longest received pulse train (t_n), seconds.
pub const MAX_DURATION_S: f64 = 3600.0;
/// Largest magnitude of a received amplitude or tail coefficient (command units): far beyond
/// any servo, small enough that the sum of [`MAX_SWITCHES`] steps and a tail term
/// `|c| τ^16 / 16!` over hours stay finite, so every setpoint is a number.
pub const MAX_MAGNITUDE: f64 = 1e12;
/// Largest real or imaginary part of a received tail zero (rad/s): `Im z τ` stays finite, so
/// the tail's cosines are numbers.
pub const MAX_TAIL_RATE: f64 = 1e9;

/// Most polynomial pieces a received command may have.
pub const MAX_PIECES: usize = 256;
/// Most coefficients of one received piece (degree 15).
pub const MAX_PIECE_SIZE: u32 = 16;

/// Why a command cannot be built or played.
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
    #[error("a value of magnitude {0} is too large (amplitudes and tail coefficients at most 1e12, tail zeros 1e9 rad/s)")]
    TooLarge(f64),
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
    #[error("a command with a tail cannot be shaped (its tail starts at one time, t_n)")]
    TailNotShapeable,
    #[error("the piece arrays do not match: {starts} starts, {ends} ends, {sizes} sizes, and the sizes sum to {sum} but there are {coefficients} coefficients")]
    PieceLengthMismatch {
        starts: usize,
        ends: usize,
        sizes: usize,
        sum: u64,
        coefficients: usize,
    },
    #[error("piece {index} on [{start}, {end}) s is not accepted: expected 0 <= start < end <= 3600 s and 1 to 16 coefficients")]
    BadPiece { index: usize, start: f64, end: f64 },
}

/// The polynomial pieces of a received command as four arrays (as
/// `slew_interfaces/msg/Solution` carries them): piece `i` is `Σ_k c_k (t − starts[i])^k` on
/// `[starts[i], ends[i])`, its coefficients the next `sizes[i]` values of `coefficients`.
#[derive(Debug, Clone, Copy, Default)]
pub struct PieceArrays<'a> {
    pub starts: &'a [f64],
    pub ends: &'a [f64],
    pub sizes: &'a [u32],
    pub coefficients: &'a [f64],
}

/// The tail of a received command as five parallel arrays (as `slew_interfaces/msg/Solution`
/// carries it): term `i` is `(re[i] + j im[i]) τ^{p[i]}/p[i]! e^{(zre[i] + j zim[i]) τ}`.
#[derive(Debug, Clone, Copy, Default)]
pub struct TailArrays<'a> {
    /// real parts of the zeros
    pub zeros_re: &'a [f64],
    /// imaginary parts of the zeros
    pub zeros_im: &'a [f64],
    /// real parts of the coefficients
    pub coefficients_re: &'a [f64],
    /// imaginary parts of the coefficients
    pub coefficients_im: &'a [f64],
    /// powers of τ
    pub powers: &'a [u32],
}

impl Command {
    /// A pulse train `Σ_j a_j 1(t − t_j)` with its tail from t_n (the last switch time) on,
    /// from raw arrays received from a peer, checked: equal lengths, at least one and at most
    /// [`MAX_SWITCHES`] switches and [`MAX_TAIL_TERMS`] tail terms, every value finite, switch
    /// times starting at 0 and not decreasing, t_n at most [`MAX_DURATION_S`], every tail term
    /// decaying (Re z < 0) with power at most [`MAX_TAIL_POWER`]. The steps are kept as
    /// received (not merged).
    pub fn from_arrays(
        switch_times: &[f64],
        amplitudes: &[f64],
        tail: TailArrays<'_>,
    ) -> Result<Command, CommandError> {
        if switch_times.len() != amplitudes.len() {
            return Err(CommandError::LengthMismatch {
                times: switch_times.len(),
                amps: amplitudes.len(),
            });
        }
        if switch_times.is_empty() {
            return Err(CommandError::Empty);
        }
        if switch_times.len() > MAX_SWITCHES {
            return Err(CommandError::TooMany(switch_times.len()));
        }
        let n = tail.zeros_re.len();
        if n > MAX_TAIL_TERMS {
            return Err(CommandError::TooMany(n));
        }
        if [
            tail.zeros_im.len(),
            tail.coefficients_re.len(),
            tail.coefficients_im.len(),
            tail.powers.len(),
        ]
        .iter()
        .any(|l| *l != n)
        {
            return Err(CommandError::TailLengthMismatch);
        }
        let mut all = switch_times
            .iter()
            .chain(amplitudes)
            .chain(tail.zeros_re)
            .chain(tail.zeros_im)
            .chain(tail.coefficients_re)
            .chain(tail.coefficients_im);
        if all.any(|v| !v.is_finite()) {
            return Err(CommandError::NotFinite);
        }
        let mut levels = amplitudes
            .iter()
            .chain(tail.coefficients_re)
            .chain(tail.coefficients_im);
        if let Some(v) = levels.find(|v| v.abs() > MAX_MAGNITUDE) {
            return Err(CommandError::TooLarge(*v));
        }
        let mut rates = tail.zeros_re.iter().chain(tail.zeros_im);
        if let Some(v) = rates.find(|v| v.abs() > MAX_TAIL_RATE) {
            return Err(CommandError::TooLarge(*v));
        }
        if switch_times[0].abs() > 1e-12 || switch_times.windows(2).any(|w| w[1] < w[0]) {
            return Err(CommandError::Unordered);
        }
        let t_n = *switch_times.last().unwrap_or(&0.0);
        if t_n > MAX_DURATION_S {
            return Err(CommandError::TooLong(t_n));
        }
        let mut terms = Vec::with_capacity(n);
        for i in 0..n {
            if tail.zeros_re[i] >= 0.0 {
                return Err(CommandError::TailNotDecaying(tail.zeros_re[i]));
            }
            if tail.powers[i] > MAX_TAIL_POWER {
                return Err(CommandError::TailPower(tail.powers[i]));
            }
            terms.push(TailTerm {
                zero: [tail.zeros_re[i], tail.zeros_im[i]],
                coefficient: [tail.coefficients_re[i], tail.coefficients_im[i]],
                power: tail.powers[i],
            });
        }
        Ok(Command {
            steps: switch_times
                .iter()
                .zip(amplitudes)
                .map(|(&time, &amplitude)| Step { time, amplitude })
                .collect(),
            pieces: Vec::new(),
            tail: terms,
            tail_start: t_n,
        })
    }
}

impl Command {
    /// `self` with the pieces of `p` added, checked: equal lengths, sizes summing to the number
    /// of coefficients, at most [`MAX_PIECES`] pieces of 1 to [`MAX_PIECE_SIZE`] coefficients,
    /// every value finite, coefficients at most [`MAX_MAGNITUDE`], each piece on
    /// `0 <= start < end <=` [`MAX_DURATION_S`]. (Bounded work per setpoint, finite values.)
    pub fn with_pieces(mut self, p: PieceArrays<'_>) -> Result<Command, CommandError> {
        let sum: u64 = p.sizes.iter().map(|&n| u64::from(n)).sum();
        if p.starts.len() != p.ends.len()
            || p.starts.len() != p.sizes.len()
            || sum != p.coefficients.len() as u64
        {
            return Err(CommandError::PieceLengthMismatch {
                starts: p.starts.len(),
                ends: p.ends.len(),
                sizes: p.sizes.len(),
                sum,
                coefficients: p.coefficients.len(),
            });
        }
        if p.starts.len() > MAX_PIECES {
            return Err(CommandError::TooMany(p.starts.len()));
        }
        let mut all = p.starts.iter().chain(p.ends).chain(p.coefficients);
        if all.any(|v| !v.is_finite()) {
            return Err(CommandError::NotFinite);
        }
        if let Some(v) = p.coefficients.iter().find(|v| v.abs() > MAX_MAGNITUDE) {
            return Err(CommandError::TooLarge(*v));
        }
        let mut at = 0usize;
        for (index, ((&start, &end), &n)) in p.starts.iter().zip(p.ends).zip(p.sizes).enumerate() {
            let on_time = 0.0 <= start && start < end && end <= MAX_DURATION_S;
            if !(on_time && (1..=MAX_PIECE_SIZE).contains(&n)) {
                return Err(CommandError::BadPiece { index, start, end });
            }
            let n = n as usize;
            self.pieces.push(PolyPiece {
                start,
                end,
                coefficients: p.coefficients[at..at + n].to_vec(),
            });
            at += n;
        }
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_are_checked_before_they_are_kept() {
        let base = || Command::from_arrays(&[0.0], &[0.0], TailArrays::default()).unwrap();
        let good = PieceArrays {
            starts: &[0.0, 1.0],
            ends: &[1.0, 2.0],
            sizes: &[2, 1],
            coefficients: &[0.0, 1.0, 1.0],
        };
        let c = base().with_pieces(good).unwrap();
        assert_eq!(c.pieces.len(), 2);
        assert_eq!(c.pieces[0].coefficients, vec![0.0, 1.0]);
        assert_eq!(c.value_at(0.5), 0.5);
        assert_eq!(c.end_time(), 2.0);
        let bad = |p: PieceArrays<'_>| base().with_pieces(p).unwrap_err();
        assert!(matches!(
            bad(PieceArrays {
                sizes: &[2, 2],
                ..good
            }),
            CommandError::PieceLengthMismatch { sum: 4, .. }
        ));
        assert!(matches!(
            bad(PieceArrays {
                ends: &[1.0],
                ..good
            }),
            CommandError::PieceLengthMismatch { .. }
        ));
        assert_eq!(
            bad(PieceArrays {
                coefficients: &[0.0, f64::NAN, 1.0],
                ..good
            }),
            CommandError::NotFinite
        );
        assert_eq!(
            bad(PieceArrays {
                coefficients: &[0.0, 1e13, 1.0],
                ..good
            }),
            CommandError::TooLarge(1e13)
        );
        for (starts, ends) in [
            ([-1.0, 1.0], [1.0, 2.0]),
            ([0.0, 2.0], [1.0, 2.0]),
            ([0.0, 1.0], [1.0, 4000.0]),
        ] {
            let e = bad(PieceArrays {
                starts: &starts,
                ends: &ends,
                ..good
            });
            assert!(matches!(e, CommandError::BadPiece { .. }), "{e}");
        }
        let e = bad(PieceArrays {
            sizes: &[0, 3],
            ..good
        });
        assert!(matches!(e, CommandError::BadPiece { index: 0, .. }), "{e}");
        let e = bad(PieceArrays {
            sizes: &[17, 0],
            coefficients: &[0.0; 17],
            ..good
        });
        assert!(matches!(e, CommandError::BadPiece { index: 0, .. }), "{e}");
    }

    const T: [f64; 3] = [0.0, 0.0031, 0.005];
    const A: [f64; 3] = [1.0, -2.0, 1.0];

    /// One real tail term `0.5 τ^power e^{re τ}` as arrays.
    struct OneTerm {
        re: [f64; 1],
        zero: [f64; 1],
        c: [f64; 1],
        power: [u32; 1],
    }

    impl OneTerm {
        fn new(re: f64, power: u32) -> OneTerm {
            OneTerm {
                re: [re],
                zero: [0.0],
                c: [0.5],
                power: [power],
            }
        }

        fn arrays(&self) -> TailArrays<'_> {
            TailArrays {
                zeros_re: &self.re,
                zeros_im: &self.zero,
                coefficients_re: &self.c,
                coefficients_im: &self.zero,
                powers: &self.power,
            }
        }
    }

    #[test]
    fn a_good_command_is_kept_as_received() {
        let c = Command::from_arrays(&T, &A, OneTerm::new(-1.0, 2).arrays()).unwrap();
        assert_eq!(c.steps.len(), 3);
        assert_eq!(c.tail_start, 0.005);
        assert_eq!(c.end_time(), 0.005);
        assert_eq!(c.tail[0].power, 2);
    }

    #[test]
    fn bad_commands_are_rejected() {
        let none = TailArrays::default();
        assert!(matches!(
            Command::from_arrays(&T, &A[..2], none),
            Err(CommandError::LengthMismatch { times: 3, amps: 2 })
        ));
        let mut t = T;
        t[1] = f64::NAN;
        assert_eq!(
            Command::from_arrays(&t, &A, none),
            Err(CommandError::NotFinite)
        );
        let t = [0.0, 0.005, 0.0031];
        assert_eq!(
            Command::from_arrays(&t, &A, none),
            Err(CommandError::Unordered)
        );
        assert_eq!(
            Command::from_arrays(&[0.1], &[1.0], none),
            Err(CommandError::Unordered)
        );
        let uneven = TailArrays {
            zeros_re: &[0.1],
            ..none
        };
        assert_eq!(
            Command::from_arrays(&T, &A, uneven),
            Err(CommandError::TailLengthMismatch)
        );
        assert_eq!(
            Command::from_arrays(&[], &[], none),
            Err(CommandError::Empty)
        );
        let many: Vec<f64> = (0..5000).map(f64::from).collect();
        assert_eq!(
            Command::from_arrays(&many, &vec![0.0; 5000], none),
            Err(CommandError::TooMany(5000))
        );
        assert_eq!(
            Command::from_arrays(&[0.0, 4000.0], &[1.0, -1.0], none),
            Err(CommandError::TooLong(4000.0))
        );
        // f64::MAX twice would sum to infinity
        assert_eq!(
            Command::from_arrays(&[0.0, 0.1], &[f64::MAX, f64::MAX], none),
            Err(CommandError::TooLarge(f64::MAX))
        );
        for (re, power, err) in [
            (0.0, 0, CommandError::TailNotDecaying(0.0)),
            (-1.0, 17, CommandError::TailPower(17)),
        ] {
            let tail = OneTerm::new(re, power);
            assert_eq!(Command::from_arrays(&T, &A, tail.arrays()), Err(err));
        }
    }
}
