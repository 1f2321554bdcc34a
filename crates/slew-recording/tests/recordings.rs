//! info / analyze / recover / replay / plot on generated recordings of a known command.

mod common;

use common::{tmp, write_known, Layout, DT_NS};
use slew_recording::analysis::{analyze, AnalyzeOptions};
use slew_recording::read::Recording;

/// The sampling residual of the 2 ms area-sampled command on the matched plant, in % of the
/// move: measured 0.051 % (2 ms area sampling, one-tick plant delay), asserted with 2x margin.
const RESIDUAL_BOUND_PCT: f64 = 0.1;

#[test]
fn analyze_reports_the_solvers_arrival_time_and_a_small_residual() {
    for with_status in [true, false] {
        let path = tmp(&format!("known-{with_status}.mcap"));
        let k = write_known(
            &path,
            &Layout {
                with_status,
                ..Default::default()
            },
        );
        let rec = Recording::read(&path).unwrap();
        assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
        assert_eq!(rec.messages.len() as u64, k.messages);
        let a = analyze(&rec, "known", &AnalyzeOptions::default());
        assert_eq!(a.driven_joint, Some(0));
        assert_eq!(a.driven_joint_name.as_deref(), Some("elevation"));
        assert_eq!(a.moves.len(), 1, "{}", a.to_text());
        let m = &a.moves[0];
        assert_eq!(m.source, if with_status { "status" } else { "setpoints" });
        let end = m.response.command_end_s.unwrap();
        assert!(
            (end - k.arrival_time).abs() <= DT_NS as f64 / 1e9,
            "command end {end} vs t_n {}",
            k.arrival_time
        );
        if with_status {
            assert_eq!(m.response.arrival_time_s, Some(k.arrival_time));
            assert_eq!(m.kind.as_deref(), Some("time_optimal"));
            assert_eq!(m.command_id.as_deref(), Some("test-1"));
            assert_eq!(m.stream.ticks_sent, Some(k.command_ticks));
            assert_eq!(m.stream.setpoints_lost, Some(0));
        }
        assert!((m.response.move_size.unwrap() - k.dy).abs() < 1e-9);
        let resid = m.response.peak_residual_pct.unwrap();
        assert!(resid < RESIDUAL_BOUND_PCT, "residual {resid} %");
        let s2 = m.response.settling_time_2pct_s.unwrap();
        assert!(s2 <= k.arrival_time + 0.01, "2 % settling {s2}");
        assert!(m.response.settling_time_5pct_s.unwrap() <= s2);
        assert!(
            m.response.rise_time_s.unwrap() > 0.0
                && m.response.rise_time_s.unwrap() < k.arrival_time
        );
        let t = a.setpoints.as_ref().unwrap();
        assert_eq!((t.gaps, t.late_ticks, t.gap_periods), (0, 0, 0));
        assert!(t.period_error_us.max.unwrap() < 1.0);
        let cmd = a
            .topics
            .iter()
            .find(|t| t.topic == "/gimbal/commands")
            .unwrap();
        assert_eq!(cmd.sequence_missing, 0);
        assert!((cmd.latency_us.p50.unwrap() - 150.0).abs() < 1e-6);
        // the JSON form serialises
        let j = serde_json::to_value(&a).unwrap();
        assert!(j["moves"][0]["settling_time_2pct_s"].is_number());
    }
}

#[test]
fn info_lists_channels_and_the_recorded_command() {
    let path = tmp("info.mcap");
    let k = write_known(&path, &Layout::default());
    let rec = Recording::read(&path).unwrap();
    let i = slew_recording::info::info(&rec, "info.mcap", "/slew/solutions");
    assert_eq!(i.profile, "ros2");
    assert_eq!(i.channels.len(), 4);
    let cmd = i
        .channels
        .iter()
        .find(|c| c.topic == "/gimbal/commands")
        .unwrap();
    assert_eq!(cmd.type_name, "std_msgs/msg/Float64MultiArray");
    assert!(cmd.has_offered_qos);
    assert!((cmd.rate_hz.unwrap() - 500.0).abs() < 0.5);
    assert_eq!(i.commands.len(), 1);
    assert_eq!(i.commands[0].arrival_time_s, k.arrival_time);
    assert!(i
        .to_text()
        .contains("Topic: /joint_states | Type: sensor_msgs/msg/JointState"));
}

/// (offset, record length) of every top-level chunk record (opcode 0x06).
fn chunk_offsets(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= b.len() {
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if b[pos] == 0x06 {
            out.push((pos, 9 + len));
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn a_truncated_file_is_read_and_recovered() {
    let path = tmp("full.mcap");
    let k = write_known(&path, &Layout::default());
    let bytes = std::fs::read(&path).unwrap();
    let cut = tmp("cut.mcap");
    // cut in the middle of the chunk that starts after 60 % of the file
    let chunks = chunk_offsets(&bytes);
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    let (at, len) = *chunks
        .iter()
        .find(|(o, _)| *o >= bytes.len() * 3 / 5)
        .unwrap_or(&chunks[chunks.len() - 1]);
    std::fs::write(&cut, &bytes[..at + len / 2]).unwrap();
    let rec = Recording::read(&cut).unwrap();
    let g = &rec.integrity;
    assert!(!g.finished);
    assert!(g.truncated_at.is_some());
    assert!(g.bytes_lost() > 0);
    assert_eq!(g.lost_chunks.len(), 1, "{}", g.describe());
    assert!(g.lost_chunks[0].message_start_time.is_some());
    let read = rec.messages.len() as u64;
    assert!(
        read > k.messages / 3 && read < k.messages,
        "{read} of {}",
        k.messages
    );
    // still analysable
    let a = analyze(&rec, "cut", &AnalyzeOptions::default());
    assert!(!a.moves.is_empty());

    let out = tmp("recovered.mcap");
    let r = slew_recording::recover(&cut, &out).unwrap();
    assert_eq!(r.messages_written, read);
    let fixed = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&fixed).unwrap().expect("a summary");
    assert_eq!(summary.stats.unwrap().message_count, read);
    let again: Vec<_> = mcap::MessageStream::new(&fixed)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(again.len() as u64, read);
    for (a, b) in again.iter().zip(&rec.messages) {
        assert_eq!(
            (a.channel.id, a.sequence, a.log_time),
            (b.channel_id, b.sequence, b.log_time)
        );
        assert_eq!(&a.data[..], &b.data[..]);
    }
    let back = Recording::read(&out).unwrap();
    assert!(back.integrity.is_intact());
    // recovering onto the input is refused
    assert!(matches!(
        slew_recording::recover(&cut, &cut),
        Err(slew_recording::ReplayError::SameInputAndOutput { .. })
    ));
}

#[test]
fn unchunked_uncompressed_files_read_the_same() {
    let a = tmp("chunked.mcap");
    let b = tmp("flat.mcap");
    write_known(&a, &Layout::default());
    write_known(
        &b,
        &Layout {
            chunked: false,
            zstd: false,
            ..Default::default()
        },
    );
    let ra = Recording::read(&a).unwrap();
    let rb = Recording::read(&b).unwrap();
    assert!(rb.integrity.is_intact());
    assert_eq!(ra.messages, rb.messages);
    // cut mid-way through a flat file: nothing but the last message is lost
    let bytes = std::fs::read(&b).unwrap();
    let cut = Recording::from_bytes(&bytes[..bytes.len() / 2]).unwrap();
    assert!(cut.integrity.lost_chunks.is_empty());
    assert!(cut.integrity.truncated_at.is_some());
    assert!(!cut.messages.is_empty());
}

#[test]
fn replay_into_a_file_keeps_bytes_order_and_never_runs_early() {
    let path = tmp("replay-in.mcap");
    write_known(&path, &Layout::default());
    let rec = Recording::read(&path).unwrap();
    let out = tmp("replay-out.mcap");
    let topics = vec!["/gimbal/commands".to_string(), "/slew/status".to_string()];
    let pacing = slew_recording::pacing::Pacing {
        rate: 20.0,
        start_s: 0.1,
        ..Default::default()
    };
    let r = slew_recording::replay::replay_to_file(&rec, &topics, &pacing, Some(&out)).unwrap();
    let sel: Vec<_> = slew_recording::replay::select(&rec, &topics)
        .into_iter()
        .filter(|m| m.log_time >= rec.time_span().unwrap().0 + 100_000_000)
        .collect();
    assert_eq!(r.messages as usize, sel.len());
    let back = Recording::read(&out).unwrap();
    assert!(back.integrity.is_intact());
    assert_eq!(back.messages.len(), sel.len());
    let (o0, b0) = (sel[0].log_time, back.messages[0].log_time);
    for (a, b) in sel.iter().zip(&back.messages) {
        assert_eq!(a.data, b.data);
        assert_eq!((a.channel_id, a.sequence), (b.channel_id, b.sequence));
        // absolute deadlines: an emission is never before its deadline (1 ms clock slack)
        let due = ((a.log_time - o0) as f64 / pacing.rate) as u64;
        assert!(b.log_time - b0 + 1_000_000 >= due);
    }
    assert!(matches!(
        slew_recording::replay::replay_to_file(&rec, &["/nope".into()], &pacing, None),
        Err(slew_recording::ReplayError::UnknownTopic { .. })
    ));
}

#[test]
fn plot_draws_one_panel_per_move() {
    let path = tmp("plot.mcap");
    write_known(&path, &Layout::default());
    let svg = tmp("plot.svg");
    let s = slew_recording::plot_recording(&path, &svg, &[]).unwrap();
    assert_eq!(s.panels, 1);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    assert!(text.contains("move 0"));
    assert!(matches!(
        slew_recording::plot_recording(&path, &svg, &["/slew/status".into()]),
        Err(slew_recording::ReplayError::NotPlottable { .. })
    ));
}
