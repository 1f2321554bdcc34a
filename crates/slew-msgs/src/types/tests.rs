use super::*;

#[test]
fn a_play_of_the_layout_before_joints_decodes_with_their_defaults() {
    let old = (
        "id".to_string(),
        String::new(),
        "zvd".to_string(),
        Time { sec: 3, nanosec: 4 },
        0.5f64,
    );
    let p: Play = crate::cdr::decode(&crate::cdr::encode(&old).unwrap()).unwrap();
    assert_eq!(
        p,
        Play {
            command_id: "id".into(),
            method: "zvd".into(),
            start_time: Time { sec: 3, nanosec: 4 },
            hold_s: 0.5,
            ..Play::default()
        }
    );
    // the new layout round-trips whole
    let full = Play {
        joints: vec!["a".into(), "b".into()],
        joint_command_ids: vec!["x".into(), String::new()],
        joint_problems_toml: vec![String::new(), "[system]".into()],
        sync: "arrival".into(),
        ..p
    };
    let back: Play = crate::cdr::decode(&crate::cdr::encode(&full).unwrap()).unwrap();
    assert_eq!(back, full);
    // the five fields of the old layout are required
    let short = crate::cdr::encode(&("id".to_string(), String::new())).unwrap();
    assert!(crate::cdr::decode::<Play>(&short).is_err());
}

#[test]
fn a_solution_recorded_before_pieces_decodes_without_pieces() {
    let s = Solution {
        command_id: "a".into(),
        method: "zvd".into(),
        switch_times: vec![0.0, 0.5],
        amplitudes: vec![0.5, 0.5],
        final_value: 1.0,
        notes: vec!["ab".into()],
        ..Default::default()
    };
    // the old layout: the first 16 fields, as a tuple encodes them (CDR has no names)
    let old = crate::cdr::encode(&(
        &s.command_id,
        &s.method,
        &s.switch_times,
        &s.amplitudes,
        &s.tail_zeros_re,
        &s.tail_zeros_im,
        &s.tail_coefficients_re,
        &s.tail_coefficients_im,
        &s.tail_powers,
        s.final_value,
        s.arrival_time,
        &s.pmp,
        s.max_residual,
        s.peak_command,
        s.solve_time_us,
        &s.notes,
    ))
    .unwrap();
    assert_eq!(
        Solution::decode_recorded(&old, false),
        Err(crate::CdrError::Truncated)
    );
    assert_eq!(Solution::decode_recorded(&old, true).unwrap(), s);
    let new = crate::cdr::encode(&s).unwrap();
    assert_eq!(Solution::decode_recorded(&new, false).unwrap(), s);
    assert!(Solution::is_legacy_schema(
        "string command_id\nstring[] notes\n"
    ));
    assert!(!Solution::is_legacy_schema(
        crate::schema::msg_text("slew_interfaces", "Solution").unwrap()
    ));
}

#[test]
fn time_conversions() {
    let t = Time::from_nanos(1_700_000_000_123_456_789);
    assert_eq!(t.sec, 1_700_000_000);
    assert_eq!(t.nanosec, 123_456_789);
    assert_eq!(t.to_nanos(), 1_700_000_000_123_456_789);
    assert!(Time::default().is_zero());
}

#[test]
fn solution_and_response_convert_both_ways() {
    let s = Solution {
        command_id: "id".into(),
        method: "zvd".into(),
        switch_times: vec![0.0, 0.5],
        amplitudes: vec![1.0, -0.5],
        tail_zeros_re: vec![-1.0],
        tail_zeros_im: vec![2.0],
        tail_coefficients_re: vec![0.1],
        tail_coefficients_im: vec![0.2],
        tail_powers: vec![1],
        final_value: 0.5,
        arrival_time: 0.5,
        pmp: "optimal".into(),
        max_residual: 1e-9,
        peak_command: 1.0,
        solve_time_us: 12.0,
        notes: vec!["a note".into()],
        piece_starts: vec![0.0],
        piece_ends: vec![0.5],
        piece_sizes: vec![2],
        piece_coefficients: vec![0.0, 1.0],
    };
    let r = SolveCommandResponse::from_solution(&s);
    assert_eq!(r.piece_coefficients, vec![0.0, 1.0]);
    assert_eq!(r.command_id, "id");
    assert_eq!(r.tail_powers, vec![1]);
    assert_eq!(r.solve_time_us, 12.0);
    assert!(r.error_kind.is_empty() && r.error_message.is_empty());
    let back = r.solution("zvd").unwrap();
    assert_eq!(
        back,
        Solution {
            notes: Vec::new(),
            ..s
        }
    );
    assert!(SolveCommandResponse::error("parse", "x")
        .solution("zvd")
        .is_none());
}
