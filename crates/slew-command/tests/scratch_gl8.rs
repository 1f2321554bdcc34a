// TEMPORARY scratch (CMD helper): closed-form tail means vs the old GL8 means. Deleted after use.
use slew_command::{Command, TailTerm};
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
fn old_mean(c: &Command, a: f64, b: f64) -> f64 {
    let len = b - a;
    let mut area = 0.0;
    for s in &c.steps { area += s.amplitude * (b - s.time.max(a)).clamp(0.0, len); }
    let lo = a.max(c.tail_start);
    if !c.tail.is_empty() && b > lo {
        let (h, m) = ((b - lo) / 2.0, (b + lo) / 2.0);
        let mut s = 0.0;
        for (x, w) in GL8 { s += w * c.tail_at(m + h * x - c.tail_start); }
        area += h * s;
    }
    area / len
}
#[test]
fn compare() {
    let mk = |t: &[f64], a: &[f64], tail: Vec<TailTerm>| Command { steps: t.iter().zip(a).map(|(&time, &amplitude)| slew_command::Step{time, amplitude}).collect(), pieces: vec![], tail, tail_start: *t.last().unwrap() };
    let sm = mk(&[0.0, 1.4826845718223771, 1.7292405492248535], &[1.0, -2.0, 1.0], vec![
        TailTerm{zero:[-0.2,0.9797958971132712], coefficient:[0.08618176017813205,0.39324582842280836], power:0},
        TailTerm{zero:[-0.2,-0.9797958971132712], coefficient:[0.08618176017813205,-0.39324582842280836], power:0}]);
    let mz = mk(&[0.0, 0.03, 0.06384008185125717], &[1.0, -2.0, 1.0], vec![
        TailTerm{zero:[-0.5026548245743669, 10.040522257058502], coefficient:[0.014066229505507654, 0.025174208718431772], power:0},
        TailTerm{zero:[-0.5026548245743669, -10.040522257058502], coefficient:[0.014066229505507654, -0.025174208718431772], power:0},
        TailTerm{zero:[-3.0, 0.0], coefficient:[0.01, 0.0], power:2}]);
    for c in [sm, mz] {
        let mut worst: f64 = 0.0; let mut same = 0; let n = 20000;
        for k in 0..n { let a = k as f64 * 0.002; let (x, y) = (c.mean_over(a, a + 0.002), old_mean(&c, a, a + 0.002)); if (x-y).abs() > worst { worst = (x-y).abs(); eprintln!("k {k} closed {x:e} gl8 {y:e} tail {:e}", c.tail_at(a - c.tail_start).abs()); } if x == y { same += 1; } }
        eprintln!("max |closed - gl8| = {worst:e}, identical {same}/{n}");
    }
}
