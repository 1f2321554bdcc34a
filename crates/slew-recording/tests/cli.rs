//! The subcommands as the `slew` binary dispatches them: parsing, output, error kinds, exit codes.

mod common;

use std::process::ExitCode;

use clap::Parser;
use slew_recording::cli::{execute, run, ReplayCommand};

#[derive(Parser)]
struct Slew {
    #[command(subcommand)]
    cmd: ReplayCommand,
}

fn parse(args: &[&str]) -> ReplayCommand {
    Slew::try_parse_from(std::iter::once("slew").chain(args.iter().copied()))
        .unwrap()
        .cmd
}

#[test]
fn bad_input_is_a_named_error_and_exit_code_2() {
    let not_mcap = common::tmp("not.mcap");
    std::fs::write(&not_mcap, b"definitely not an mcap file").unwrap();
    let empty = common::tmp("empty.mcap");
    std::fs::write(&empty, slew_recording::read::MAGIC).unwrap();
    let n = not_mcap.to_str().unwrap();
    let e = empty.to_str().unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["info", "/nonexistent/x.mcap"], "read"),
        (&["info", n, "--json"], "not_mcap"),
        (&["analyze", e], "empty"),
        (&["analyze", n, "--period-ms", "0"], "bad_option"),
        (&["replay", e, "--clock", "--dry-run"], "bad_option"),
        (
            &["replay", e, "--qos-depth", "100", "--dry-run"],
            "bad_option",
        ),
        (
            &[
                "replay",
                e,
                "--wait-matching-subscriptions",
                "1",
                "--out",
                "x.mcap",
            ],
            "bad_option",
        ),
    ];
    for (args, kind) in cases {
        let err = execute(&parse(args)).unwrap_err();
        assert_eq!(err.kind(), kind, "{args:?}: {err}");
        assert!(err.is_bad_input());
        assert_eq!(run(parse(args)), ExitCode::from(2), "{args:?}");
    }
}

#[test]
fn json_outputs_parse() {
    let path = common::tmp("cli.mcap");
    common::write_known(&path, &common::Layout::default());
    let p = path.to_str().unwrap();
    let info: serde_json::Value =
        serde_json::from_str(&execute(&parse(&["info", p, "--json"])).unwrap()).unwrap();
    assert_eq!(info["channels"].as_array().unwrap().len(), 4);
    assert_eq!(info["integrity"]["finished"], true);
    let an: serde_json::Value =
        serde_json::from_str(&execute(&parse(&["analyze", p, "--json"])).unwrap()).unwrap();
    assert_eq!(an["moves"][0]["source"], "status");
    assert!(an["setpoints"]["period_error_us"]["p99"].is_number());
    let bytes = std::fs::read(&path).unwrap();
    let cut = common::tmp("cli-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = common::tmp("cli-recovered.mcap");
    let rc: serde_json::Value = serde_json::from_str(
        &execute(&parse(&[
            "recover",
            cut.to_str().unwrap(),
            out.to_str().unwrap(),
            "--json",
        ]))
        .unwrap(),
    )
    .unwrap();
    assert!(rc["messages_written"].as_u64().unwrap() > 0);
    assert_eq!(rc["input_integrity"]["finished"], false);
    let text = execute(&parse(&[
        "replay",
        p,
        "--rate",
        "100",
        "--topics",
        "/slew/status",
        "--dry-run",
    ]))
    .unwrap();
    assert!(text.starts_with("replayed 2 messages"), "{text}");
}
