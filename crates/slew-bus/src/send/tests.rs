//! The answer printed as `slew solve` prints it (solved and designed), a malformed answer, and
//! an unknown kind refused before the bus.

use super::*;
use serde_json::json;
use slew_design::Designed;
use slew_solver::Solution;

fn problem() -> Problem {
    Problem::from_toml_str(
        "[system]\nmodes = [{ hz = 1.0, zeta = 0.0 }]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.5\n",
    )
    .unwrap()
}

#[test]
fn a_solver_answer_prints_as_slew_solve_prints_it() {
    let p = problem();
    let sol = slew_solver::solve(&p).unwrap();
    let msg = crate::solve::to_msg("id-1", &CommandKind::TimeOptimal, &sol);
    let r = SolveCommandResponse::from_solution(&msg);
    let text = render(&r, CommandKind::TimeOptimal, p.command_label(), false).unwrap();
    // the notes do not travel in the response; everything else is the same table
    let want = Solution {
        notes: Vec::new(),
        ..sol.clone()
    }
    .table("time-optimal");
    assert_eq!(text, format!("{want}command_id: id-1\n"));
    let j: serde_json::Value =
        serde_json::from_str(&render(&r, CommandKind::TimeOptimal, "", true).unwrap()).unwrap();
    assert_eq!(j["command_id"], "id-1");
    assert_eq!(j["switch_times"], json!(sol.switch_times));
    assert_eq!(j["verification"]["pmp"], "optimal");
}

#[test]
fn a_designed_answer_prints_as_slew_solve_kind_prints_it() {
    let p = problem();
    let kind: CommandKind = "zvd".parse().unwrap();
    let d = slew_design::design(&p, &kind).unwrap();
    let msg = crate::solve::solve(&p, &kind, "id-2").unwrap();
    let r = SolveCommandResponse::from_solution(&msg);
    let text = render(&r, kind, "", false).unwrap();
    let want = Designed {
        notes: Vec::new(),
        ..d
    }
    .table();
    assert_eq!(text, format!("{want}command_id: id-2\n"));
}

#[test]
fn a_malformed_answer_is_an_error_not_a_panic() {
    let r = SolveCommandResponse {
        command_id: "x".into(),
        pmp: "optimal".into(),
        switch_times: vec![0.0, 1.0],
        amplitudes: vec![1.0],
        ..Default::default()
    };
    assert!(render(&r, CommandKind::TimeOptimal, "", false).is_err());
    let r = SolveCommandResponse {
        pmp: "not_applicable".into(),
        switch_times: vec![f64::NAN],
        amplitudes: vec![1.0],
        ..Default::default()
    };
    assert!(render(&r, CommandKind::Step, "", false).is_err());
}

#[test]
fn an_unknown_kind_is_refused_before_the_bus() {
    let a = SendArgs {
        problem: Some("p.toml".into()),
        axis: Vec::new(),
        sync: None,
        kind: Some("zvq".into()),
        json: false,
        config: "c.toml".into(),
        play: false,
        wait: false,
        hold: None,
        wait_matching_subscriptions: 1,
        timeout: Duration::from_secs(1),
    };
    let e = kind_of(&a, "").unwrap_err();
    assert_eq!((e.kind(), e.exit_code()), ("bad_method", 2));
    assert!(e.to_string().contains("zvq"), "{e}");
}
