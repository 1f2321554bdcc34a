//! A recorded live-shaped stream explained offline: which target each tick held.
//!
//! The loop ([`super::stream`]) takes, before each tick, every target that has arrived and
//! holds the newest; so the input of tick k is the input of tick k - 1 or a target published
//! after it. Given the targets in publishing order and the recorded setpoint arrays,
//! [`held_targets`] finds for every tick the input that makes the offline [`FilterBank`] (the
//! same filters, at rest at the first tick's input) give the recorded array **bit for bit**:
//! the input held before, else the first later target that does. A tick that no such input
//! explains is an error: the stream is not the filter of those targets. Which tick a target
//! landed on depends on when it arrived (a live stream); that the output is the filter of the
//! held input does not.

use super::FilterBank;

/// Per tick, the target it held (`None`: the initial input, before the first target), or the
/// first tick (its index) that no held input explains.
pub fn held_targets(
    bank: &FilterBank,
    initial: &[f64],
    targets: &[Vec<f64>],
    setpoints: &[Vec<f64>],
) -> Result<Vec<Option<usize>>, usize> {
    let mut bank = bank.clone();
    let mut held: Option<usize> = None;
    let mut out = vec![0.0; initial.len()];
    let mut per_tick = Vec::with_capacity(setpoints.len());
    for (k, y) in setpoints.iter().enumerate() {
        let first = held.map_or(0, |i| i + 1);
        let input = |c: Option<usize>| c.map_or(initial, |i| targets[i].as_slice());
        let found = std::iter::once(held)
            .chain((first..targets.len()).map(Some))
            .find_map(|c| {
                let mut b = bank.clone();
                b.push(input(c), &mut out);
                (out == *y).then_some((c, b))
            });
        let (c, b) = found.ok_or(k)?;
        held = c;
        bank = b;
        per_tick.push(c);
    }
    Ok(per_tick)
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_shaping::{DelayMode, Mode, ShaperKind};

    fn bank(initial: &[f64]) -> FilterBank {
        let zvd = ShaperKind::Zvd.design(Mode::new(2.0, 0.05)).unwrap();
        FilterBank::new(&[Some(zvd), None], 0.002, DelayMode::Interpolated, initial).unwrap()
    }

    #[test]
    fn each_tick_is_explained_by_the_target_it_held_and_a_foreign_one_is_found() {
        let initial = [0.1, -0.2];
        let targets = vec![vec![0.3, 0.0], vec![0.35, 0.1], vec![0.5, 0.2]];
        // the loop held: initial x3, target 0 x5, (target 1 superseded within a tick) target 2
        let held = [
            None,
            None,
            None,
            Some(0),
            Some(0),
            Some(0),
            Some(0),
            Some(0),
        ]
        .into_iter()
        .chain(std::iter::repeat_n(Some(2), 400))
        .collect::<Vec<_>>();
        let mut b = bank(&initial);
        let mut out = vec![0.0; 2];
        let setpoints: Vec<Vec<f64>> = held
            .iter()
            .map(|h| {
                b.push(h.map_or(&initial[..], |i| &targets[i]), &mut out);
                out.clone()
            })
            .collect();
        assert_eq!(
            held_targets(&bank(&initial), &initial, &targets, &setpoints),
            Ok(held.clone())
        );
        // a setpoint no held input gives: the tick is named
        let mut bad = setpoints.clone();
        bad[6][0] += 1e-15;
        assert_eq!(
            held_targets(&bank(&initial), &initial, &targets, &bad),
            Err(6)
        );
        // targets out of order cannot explain the stream either
        let swapped = vec![targets[2].clone(), targets[1].clone(), targets[0].clone()];
        assert!(held_targets(&bank(&initial), &initial, &swapped, &setpoints).is_err());
    }
}
