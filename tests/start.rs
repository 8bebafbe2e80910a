//! `dora up` + `dora start`, the way dora runs in production: a coordinator and a
//! daemon on non-default loopback ports (so a user's own never clash), the default
//! graph started on them, its session checked, and both torn down.

mod common;

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use foresight_recording::Session;

/// A port that was free a moment ago on loopback.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn dora(dir: &Path) -> Command {
    let mut c = Command::new(foresight::dataflow::dora());
    let bin = foresight::dataflow::dora();
    if let Some(bin) = bin.parent().filter(|b| b.join("python").exists()) {
        let path = std::env::var("PATH").unwrap_or_default();
        c.env("PATH", format!("{}:{path}", bin.display()));
    }
    c.current_dir(dir).stdin(Stdio::null());
    c
}

/// Kills the coordinator and daemon however the test ends.
struct Cluster(Vec<Child>);

impl Drop for Cluster {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn dora_start_runs_the_default_graph_on_a_running_daemon() {
    common::require_binaries(&common::DEFAULT_GRAPH_NODES);
    let dir = tempfile::tempdir().unwrap();
    let (port, listen) = (free_port().to_string(), free_port().to_string());
    let log = |name: &str| std::fs::File::create(dir.path().join(name)).unwrap();
    let coordinator = dora(dir.path())
        .args([
            "coordinator",
            "--interface",
            "127.0.0.1",
            "--port",
            &port,
            "--store",
            "memory",
        ])
        .stdout(log("coordinator.log"))
        .stderr(log("coordinator.err"))
        .spawn()
        .unwrap();
    let mut cluster = Cluster(vec![coordinator]);
    let daemon = dora(dir.path())
        .args([
            "daemon",
            "--coordinator-addr",
            "127.0.0.1",
            "--coordinator-port",
            &port,
        ])
        .args(["--local-listen-port", &listen, "--zenoh-no-multicast"])
        .stdout(log("daemon.log"))
        .stderr(log("daemon.err"))
        .spawn()
        .unwrap();
    cluster.0.push(daemon);
    // The daemon has registered once `dora list` answers.
    let started = Instant::now();
    loop {
        let ok = dora(dir.path())
            .args(["list", "--coordinator-port", &port])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the coordinator never answered"
        );
        std::thread::sleep(Duration::from_millis(300));
    }

    let out = dir.path().join("annotated.mcap");
    let root = common::root();
    let doc = common::default_graph(
        &out,
        &dir.path().join("s.rrd"),
        &dir.path().join("policy.json"),
    );
    let yaml = dir.path().join("dataflow.yml");
    std::fs::write(&yaml, serde_yaml::to_string(&doc).unwrap()).unwrap();
    // The coordinator answers before the daemon has registered with it: until
    // then `dora start` refuses with "no unnamed daemon connections". Retry that.
    let started = Instant::now();
    let (run, text) = loop {
        let run = dora(dir.path())
            .args([
                "start",
                yaml.to_str().unwrap(),
                "--coordinator-port",
                &port,
                "--attach",
            ])
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        if run.status.success()
            || !text.contains("no unnamed daemon connections")
            || started.elapsed() > Duration::from_secs(30)
        {
            break (run, text);
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    assert!(run.status.success(), "dora start failed:\n{text}");

    // The session it wrote is the bundled one replayed whole.
    let original = Session::open_intact(root.join("recordings/pick-place-v3.mcap")).unwrap();
    let written = Session::open_intact(&out).unwrap();
    assert_eq!(
        written.topic("frames").count(),
        original.topic("frames").count()
    );
    assert_eq!(written.info.episodes, original.info.episodes);
    assert!(written.topic("policy_action").count() > 0);

    // `dora destroy` stops the daemon and the coordinator. (It may report "failed
    // to send control request" when the coordinator exits before it answers, so
    // what is checked is that both processes end.)
    let _ = dora(dir.path())
        .args(["destroy", "--coordinator-port", &port])
        .output()
        .unwrap();
    let started = Instant::now();
    for (name, child) in ["coordinator", "daemon"].iter().zip(&mut cluster.0) {
        while child.try_wait().unwrap().is_none() {
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "the {name} still runs after `dora destroy`"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}
