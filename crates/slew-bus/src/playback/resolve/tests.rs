//! Plays resolved by id (now, later or never), by inline problems solved off the loop (in
//! order, within the budget), and for two joints.

use super::*;

fn resolver() -> (Resolver, mpsc::Receiver<LoopMsg>) {
    let (r, rx, _) = resolver_with(Duration::from_secs(5));
    (r, rx)
}

type Solved = tokio::sync::mpsc::UnboundedReceiver<InlineSolved>;

fn resolver_with(budget: Duration) -> (Resolver, mpsc::Receiver<LoopMsg>, Solved) {
    resolver_on(&["j"], budget)
}

/// A resolver for the joints `names`, the first driven.
fn resolver_on(names: &[&str], budget: Duration) -> (Resolver, mpsc::Receiver<LoopMsg>, Solved) {
    let s = LoopSettings {
        queue_depth: 4,
        sample_capacity: 16,
        joints: names.len(),
        initial: vec![0.0; names.len()],
        ..LoopSettings::default()
    };
    let (tx, rx) = mpsc::channel();
    let (solved, solved_rx) = tokio::sync::mpsc::unbounded_channel();
    let names = names.iter().map(|n| n.to_string()).collect();
    (
        Resolver::new(s, names, 0.199, tx, budget, solved),
        rx,
        solved_rx,
    )
}

fn solution(id: &str) -> Solution {
    Solution {
        command_id: id.into(),
        switch_times: vec![0.0, 0.01],
        amplitudes: vec![1.0, -0.5],
        ..Default::default()
    }
}

fn summary(m: LoopMsg) -> (String, Result<u64, String>) {
    match m {
        LoopMsg::Play(j) => (j.command_id().to_string(), Ok(j.n_ticks())),
        LoopMsg::Reject { command_id, reason } => (command_id, Err(reason)),
    }
}

#[tokio::test]
async fn plays_by_id_now_later_or_never() {
    let (mut r, rx) = resolver();
    r.on_solution(&solution("a"));
    // known: played at once, with its hold (10 ms + 0.499 s: n = ceil(254.5) + 1)
    let hold = |id: &str, hold_s: f64| Play {
        command_id: id.into(),
        hold_s,
        ..Default::default()
    };
    r.on_play(hold("a", 0.499));
    assert_eq!(summary(rx.try_recv().unwrap()), ("a".into(), Ok(256)));
    // hold 0, negative or not finite: the default 0.199 s (n = ceil(104.5) + 1)
    for h in [0.0, -1.0, f64::NAN] {
        r.on_play(hold("a", h));
        assert_eq!(summary(rx.try_recv().unwrap()), ("a".into(), Ok(106)));
    }
    // unknown: waits for its solution
    r.on_play(hold("b", 0.499));
    r.on_play(hold("c", 0.499));
    assert!(rx.try_recv().is_err());
    r.on_solution(&solution("b"));
    assert_eq!(summary(rx.try_recv().unwrap()), ("b".into(), Ok(256)));
    assert!(rx.try_recv().is_err());
    // ... at most PENDING_WAIT
    r.expire(Instant::now());
    assert!(rx.try_recv().is_err());
    r.expire(Instant::now() + PENDING_WAIT);
    assert_eq!(
        summary(rx.try_recv().unwrap()),
        ("c".into(), Err("unknown command id \"c\"".into()))
    );
    // neither id nor problem
    r.on_play(Play::default());
    assert_eq!(
        summary(rx.try_recv().unwrap()),
        (
            String::new(),
            Err("Play has neither command_id nor problem_toml".into())
        )
    );
    // a solution that cannot be played is not remembered
    r.on_solution(&Solution {
        command_id: "bad".into(),
        ..Default::default()
    });
    r.on_play(hold("bad", 0.499));
    assert!(rx.try_recv().is_err());
}

const INLINE: &str = "[system]\npoles = [[-1.0, 0.0], [-2.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.25\n";

fn inline_play() -> Play {
    Play {
        problem_toml: INLINE.into(),
        hold_s: 0.1,
        ..Default::default()
    }
}

#[tokio::test]
async fn an_inline_problem_is_solved_off_the_loop_and_keeps_its_place() {
    let (mut r, rx, mut solved) = resolver_with(Duration::from_secs(30));
    r.on_solution(&solution("a"));
    // on_play hands the problem to the solver task; the Play by id after it waits for it
    r.on_play(inline_play());
    r.on_play(Play {
        command_id: "a".into(),
        hold_s: 0.1,
        ..Default::default()
    });
    assert!(rx.try_recv().is_err());
    r.on_inline_solved(solved.recv().await.unwrap());
    let first = summary(rx.try_recv().unwrap());
    assert!(first.0.starts_with("play-") && first.1.is_ok(), "{first:?}");
    assert_eq!(summary(rx.try_recv().unwrap()).0, "a");
    // nothing held any more: a Play by id goes at once
    r.on_play(Play {
        command_id: "a".into(),
        ..Default::default()
    });
    assert_eq!(summary(rx.try_recv().unwrap()).0, "a");
    // a bad problem comes back as a reject with the solver's reason
    r.on_play(Play {
        problem_toml: "[system\n".into(),
        ..Default::default()
    });
    r.on_inline_solved(solved.recv().await.unwrap());
    let (_, e) = summary(rx.try_recv().unwrap());
    assert!(e.is_err(), "{e:?}");
}

#[tokio::test]
async fn an_inline_solve_past_the_budget_is_rejected_by_the_budget() {
    let (mut r, rx, mut solved) = resolver_with(Duration::from_nanos(1));
    r.on_play(inline_play());
    r.on_inline_solved(solved.recv().await.unwrap());
    let (id, e) = summary(rx.try_recv().unwrap());
    assert!(id.starts_with("play-"));
    let e = e.unwrap_err();
    assert!(e.contains("timeout") && e.contains("serve.budget_s"), "{e}");
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[tokio::test]
async fn a_play_of_two_joints_by_id_waits_for_both_and_lasts_the_longer() {
    let (mut r, rx, _) = resolver_on(&["el", "az"], Duration::from_secs(5));
    r.on_solution(&solution("a"));
    let long = Solution {
        command_id: "b".into(),
        switch_times: vec![0.0, 0.1],
        amplitudes: vec![1.0, -0.5],
        ..Default::default()
    };
    let play = Play {
        joints: strings(&["az", "el"]),
        joint_command_ids: strings(&["a", "b"]),
        hold_s: 0.01,
        ..Default::default()
    };
    r.on_play(play.clone());
    assert!(rx.try_recv().is_err(), "b is not known yet");
    r.on_solution(&long);
    // 0.1 s + 0.01 s hold: n = ceil(55) + 1 = 56 (the 10 ms command alone would be 11)
    assert_eq!(summary(rx.try_recv().unwrap()), ("a+b".into(), Ok(56)));
    // one still unknown at expiry is named
    r.on_play(Play {
        joint_command_ids: strings(&["a", "zz"]),
        ..play
    });
    r.expire(Instant::now() + PENDING_WAIT);
    assert_eq!(
        summary(rx.try_recv().unwrap()),
        ("a+zz".into(), Err("unknown command id \"zz\"".into()))
    );
    // a bad Play is rejected at once, with the rule it breaks
    r.on_play(Play {
        joints: strings(&["tilt"]),
        joint_command_ids: strings(&["a"]),
        ..Default::default()
    });
    let (_, e) = summary(rx.try_recv().unwrap());
    assert!(e.unwrap_err().contains("unknown joint \"tilt\""));
}

const RIGID: &str = "[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n";
const RIGID_QUARTER: &str = "[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.25\n";

#[tokio::test]
async fn inline_problems_of_two_joints_solve_together_and_name_a_failing_joint() {
    let (mut r, rx, mut solved) = resolver_on(&["el", "az"], Duration::from_secs(30));
    let play = Play {
        joints: strings(&["el", "az"]),
        joint_problems_toml: strings(&[RIGID, RIGID_QUARTER]),
        sync: "arrival".into(),
        hold_s: 0.01,
        ..Default::default()
    };
    r.on_play(play.clone());
    r.on_inline_solved(solved.recv().await.unwrap());
    // both arrive at 2 s (the bang-bang of dy = 1 at +-1): n = ceil(2.01 / 0.002) + 1
    let (id, n) = summary(rx.try_recv().unwrap());
    assert!(id.starts_with("play-"), "{id}");
    assert_eq!(n, Ok(1006));
    // a problem that fails is named by its joint
    r.on_play(Play {
        joint_problems_toml: strings(&[RIGID, "[system\n"]),
        ..play
    });
    r.on_inline_solved(solved.recv().await.unwrap());
    let (_, e) = summary(rx.try_recv().unwrap());
    let e = e.unwrap_err();
    assert!(e.starts_with("joint \"az\": "), "{e}");
}
