//! What the multi-process bus tests (`multi_process`, `flood`, ...) share: where the repository, the
//! scenario config and the `slew` binary are, where their output goes, a runtime, and
//! [`Nodes`], the `slew` child processes of one test.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use futures::StreamExt;
use slew_bus::client::SolveClient;
use slew_bus::config::{BusConfig, DemoCommand};
use slew_bus::dds;
use slew_msgs::{Play, PlaybackStatus};

/// `RUST_LOG` of a node started with [`Nodes::start`]: warnings, DDS libraries quiet.
pub const QUIET_LOG: &str = "warn,rustdds=off,ros2_client=error";

/// How long [`Nodes::stop`] waits for the nodes to exit after SIGINT before it kills them.
const STOP_WAIT: Duration = Duration::from_secs(60);

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped scenario config, `config/mace.toml`.
pub fn config_path() -> PathBuf {
    repo().join("config/mace.toml")
}

/// The `slew` binary: `SLEW_BIN`, else `slew` or the bus-only `slew-bus` in the target
/// directory of this test. Panics if there is none.
pub fn slew_bin() -> PathBuf {
    if let Ok(p) = std::env::var("SLEW_BIN") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    ["slew", "slew-bus"]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.exists())
        .unwrap_or_else(|| {
            panic!(
                "no slew binary in {}; run `cargo build` first or set SLEW_BIN",
                dir.display()
            )
        })
}

/// The directory the test writes to (created): `SLEW_BUS_OUT`, else `<tmp>/<name>-<pid>`.
pub fn out_dir(name: &str) -> PathBuf {
    let d = std::env::var("SLEW_BUS_OUT").map_or_else(
        |_| std::env::temp_dir().join(format!("{name}-{}", std::process::id())),
        PathBuf::from,
    );
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The demo command of the config whose name says "no zeros" (the shipped one has one; panics
/// if there is none).
pub fn no_zeros_command(c: &BusConfig) -> &DemoCommand {
    c.demo
        .commands
        .iter()
        .find(|c| c.name.contains("no zeros"))
        .expect("no-zeros command in mace.toml")
}

/// A two-worker tokio runtime for the test process's own participants.
pub fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// The first status of command `id` at `state` or later.
pub async fn wait_status<S, I, E>(st: &mut S, id: &str, state: u8) -> PlaybackStatus
where
    S: futures::Stream<Item = Result<(PlaybackStatus, I), E>> + Unpin,
{
    tokio::time::timeout(Duration::from_secs(60), async {
        while let Some(r) = st.next().await {
            if let Ok((s, _)) = r {
                if s.command_id == id && s.state >= state {
                    return s;
                }
            }
        }
        panic!("status stream ended");
    })
    .await
    .expect("status")
}

/// Wait until the recorder's diagnostics say it holds the status `s` (at most 120 s; a
/// recorder starved of CPU can run seconds behind); panics if it never does. Before stopping
/// the recorder, so that the recording holds the move's final status.
pub async fn recorded(node: &mut ros2_client::Node, c: &BusConfig, s: &PlaybackStatus) {
    let t = Instant::now();
    let ok = slew_bus::recorder::wait_recorded(
        node,
        c,
        &c.topics.status,
        s.stamp.to_nanos(),
        Duration::from_secs(120),
    )
    .await
    .expect("a diagnostics reader");
    assert!(
        ok,
        "the recorder never took the status of {} published at {} ns",
        s.command_id,
        s.stamp.to_nanos()
    );
    eprintln!(
        "the recorder held the final status of {} {:.0} ms after the test got it",
        s.command_id,
        t.elapsed().as_secs_f64() * 1e3
    );
}

/// The test's participant: a solve client, a Play publisher and a status reader.
pub struct Session {
    pub node: ros2_client::Node,
    pub client: slew_bus::client::SolveCaller,
    pub play: ros2_client::Publisher<Play>,
    pub status: ros2_client::Subscription<PlaybackStatus>,
}

/// A participant with [`Session`]'s endpoints, matched with the solver service on the first
/// participant (issue 14: asserted); with `wait_playback`, also with the playback's Play reader,
/// then 3 s for the other nodes to discover each other.
pub async fn session(c: &BusConfig, name: &str, wait_playback: bool) -> Session {
    let SolveClient {
        node,
        client,
        extra: (play, status),
    } = SolveClient::connect(c, name, |node| dds::player_endpoints(node, c))
        .await
        .expect("service");
    assert_eq!(
        client.attempts, 1,
        "issue 14: solver service matched only on attempt {}",
        client.attempts
    );
    if wait_playback {
        assert!(
            slew_bus::client::wait_for_subscription(&play, &node, Duration::from_secs(30)).await,
            "playback"
        );
        // the recorder and the plant discover the others meanwhile
        tokio::time::sleep(Duration::from_secs(3)).await;
    }
    Session {
        node,
        client,
        play,
        status,
    }
}

/// Wait until the recorder has taken a setpoint published after now (the idle stream goes on
/// at 500 Hz), from a participant of its own; panics if it has not within 120 s. Before
/// stopping nodes whose last messages the test reads from the recording: a node that exits
/// takes with it what it published and the recorder had not taken yet.
pub fn recorder_caught_up(c: &BusConfig) {
    rt().block_on(async {
        let ctx = dds::context(c).expect("a DDS context");
        let mut node = dds::node(&ctx, "caught_up").expect("a node");
        dds::spawn_spinner(&mut node).expect("a spinner");
        let t = slew_msgs::system_now_ns();
        let ok = slew_bus::recorder::wait_recorded(
            &mut node,
            c,
            &c.topics.commands,
            t,
            Duration::from_secs(120),
        )
        .await
        .expect("a diagnostics reader");
        assert!(
            ok,
            "the recorder has not caught up with the stream in 120 s"
        );
    });
}

/// Every node exited with code 0 (the `(name, code)`s of [`Nodes::stop`]).
pub fn assert_clean_exit(codes: &[(String, Option<i32>)]) {
    for (n, code) in codes {
        assert_eq!(*code, Some(0), "{n} exited with {code:?}");
    }
}

/// Child processes of [`slew_bin`] (named by their first argument, the subcommand), run in
/// [`repo`] with stdin closed; stopped with SIGINT (then SIGKILL) when dropped.
pub struct Nodes(Vec<(String, Child)>);

impl Nodes {
    /// One node per argument list, each with [`QUIET_LOG`] and this process's stderr.
    pub fn start(specs: &[&[&str]]) -> Nodes {
        let specs: Vec<_> = specs.iter().map(|a| (*a, QUIET_LOG, None)).collect();
        Nodes::start_logged(&specs)
    }

    /// One node per `(arguments, RUST_LOG, stderr file)`; no file: this process's stderr.
    pub fn start_logged(specs: &[(&[&str], &str, Option<&Path>)]) -> Nodes {
        let bin = slew_bin();
        let mut v = Vec::new();
        for (args, log, stderr) in specs {
            let err = match stderr {
                Some(p) => Stdio::from(std::fs::File::create(p).unwrap()),
                None => Stdio::inherit(),
            };
            let c = Command::new(&bin)
                .args(*args)
                .current_dir(repo())
                .env("RUST_LOG", log)
                .stdin(Stdio::null())
                .stderr(err)
                .spawn()
                .unwrap_or_else(|e| panic!("start {} {args:?}: {e}", bin.display()));
            v.push((args[0].to_string(), c));
        }
        Nodes(v)
    }

    /// Start one more node (as [`Nodes::start`]; e.g. a restart after [`Nodes::kill`]).
    pub fn spawn(&mut self, args: &[&str]) {
        let mut more = Nodes::start(&[args]);
        self.0.append(&mut more.0);
    }

    /// Send `signal` to the node started as `name` and wait for it to end (at most
    /// [`STOP_WAIT`], then SIGKILL); it is no longer one of the nodes. Returns its exit code
    /// (`None`: ended by a signal). Panics if there is no such node.
    pub fn signal(&mut self, name: &str, signal: i32) -> Option<i32> {
        let i = self.0.iter().position(|(n, _)| n == name).expect(name);
        let (_, mut c) = self.0.remove(i);
        unsafe { libc::kill(c.id() as libc::pid_t, signal) };
        exit_code(&mut c, Instant::now())
    }

    /// The process id of the node started as `name` (its subcommand). Panics if none.
    pub fn pid(&self, name: &str) -> u32 {
        self.0.iter().find(|(n, _)| n == name).expect(name).1.id()
    }

    /// SIGINT every node and wait (SIGKILL what has not exited after [`STOP_WAIT`]); returns
    /// the exit codes (`None`: killed or ended by a signal), in start order. The recorder
    /// (`record`) is stopped last, once the others have exited, so that it holds all they
    /// published. Afterwards there are no nodes.
    pub fn stop(&mut self) -> Vec<(String, Option<i32>)> {
        let mut codes: Vec<_> = self.0.iter().map(|(n, _)| (n.clone(), None)).collect();
        for recorders in [false, true] {
            let phase: Vec<usize> = (0..self.0.len())
                .filter(|&i| (self.0[i].0 == "record") == recorders)
                .collect();
            for &i in &phase {
                unsafe { libc::kill(self.0[i].1.id() as libc::pid_t, libc::SIGINT) };
            }
            let t = Instant::now();
            for &i in &phase {
                codes[i].1 = exit_code(&mut self.0[i].1, t);
            }
        }
        self.0.clear();
        codes
    }
}

/// Wait for `c` to exit (SIGKILL it once [`STOP_WAIT`] has passed since `since`): its exit
/// code, `None` when ended by a signal.
fn exit_code(c: &mut Child, since: Instant) -> Option<i32> {
    loop {
        match c.try_wait() {
            Ok(Some(s)) => return s.code(),
            Ok(None) if since.elapsed() < STOP_WAIT => {
                std::thread::sleep(Duration::from_millis(10))
            }
            _ => {
                let _ = c.kill();
                let _ = c.wait();
                return None;
            }
        }
    }
}

/// The four nodes of the shipped scenario as separate processes, the recorder writing to
/// `out` (removed first): `record`, `serve`, `plant`, `play`.
pub fn start_bus(out: &Path) -> Nodes {
    let _ = std::fs::remove_file(out);
    let (cp, os) = (
        config_path().display().to_string(),
        out.display().to_string(),
    );
    Nodes::start(&[
        &["record", "--config", &cp, "--out", &os],
        &["serve", "--config", &cp],
        &["plant", "--config", &cp],
        &["play", "--config", &cp],
    ])
}

impl Drop for Nodes {
    fn drop(&mut self) {
        self.stop();
    }
}
