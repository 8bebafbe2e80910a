//! End to end: a recorder killed with SIGKILL mid-session leaves a readable file.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use foresight_recording::Session;

#[test]
fn a_recorder_killed_mid_session_leaves_every_complete_chunk_readable() {
    common::require_binaries(&common::DEFAULT_GRAPH_NODES);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.mcap");
    let root = common::root();
    // Recorded timing (~6 s for the bundled session) so there is time to kill it.
    let doc = common::rewrite("dataflow.yml", |id, node| match id {
        "camera" => {
            common::replace_arg(
                node,
                "recordings/",
                &format!("{}/recordings/", root.display()),
            );
            common::replace_arg(node, "--pace ack", "--pace recorded");
        }
        "recorder" => common::replace_arg(
            node,
            "out/annotated.mcap",
            &format!("{} --chunk-size-bytes 65536", out.display()),
        ),
        "viewer" => common::replace_arg(
            node,
            "out/session.rrd",
            &dir.path().join("s.rrd").to_string_lossy(),
        ),
        "policy" => common::point_policy(node, &dir.path().join("policy.json")),
        _ => {}
    });
    let yaml = dir.path().join("dataflow.yml");
    std::fs::write(&yaml, serde_yaml::to_string(&doc).unwrap()).unwrap();
    let mut dora = Command::new(foresight::dataflow::dora())
        .args(["run", yaml.to_str().unwrap(), "--stop-after", "60s"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the recorder has written a few chunks, then SIGKILL it.
    let started = Instant::now();
    while std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0) < 2_000_000 {
        assert!(
            started.elapsed() < Duration::from_secs(40),
            "the recorder wrote nothing"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let killed = Command::new("pkill")
        .args(["-KILL", "-f", &out.to_string_lossy()])
        .status()
        .unwrap();
    assert!(killed.success(), "no recorder process to kill");
    let _ = dora.wait();

    let s = Session::open(&out).unwrap();
    assert!(
        !s.finished,
        "the killed recorder could not have written its summary"
    );
    let damage = s
        .damage
        .as_ref()
        .expect("an unfinished file reports damage");
    let frames = s.topic("frames").count();
    assert!(frames > 10, "only {frames} frames survived");
    assert!(frames < 354, "the recorder was killed before the end");
    // What survived is exactly the beginning of the bundled session, topic by
    // topic: no message of any recorded topic is lost before the damage, none altered.
    let original = Session::open_intact(root.join("recordings/pick-place-v3.mcap")).unwrap();
    let mut topics: Vec<&str> = original
        .messages
        .iter()
        .filter(|m| m.is_lossless())
        .map(|m| m.topic.as_str())
        .collect();
    topics.sort_unstable();
    topics.dedup();
    assert!(topics.len() >= 6, "{topics:?}");
    for topic in topics {
        let (theirs, ours): (Vec<_>, Vec<_>) =
            (original.topic(topic).collect(), s.topic(topic).collect());
        assert!(
            ours.len() <= theirs.len(),
            "{topic}: more messages than the original"
        );
        for (i, (a, b)) in theirs.iter().zip(&ours).enumerate() {
            assert_eq!(
                a.data, b.data,
                "{topic}: message {i} differs from the original"
            );
        }
        // Every per-step topic kept its first messages (episode events are rare).
        if topic != "episode" {
            assert!(!ours.is_empty(), "{topic}: nothing survived");
        }
    }
    let err = s.require_intact().unwrap_err().to_string();
    assert!(err.contains(&damage.offset.to_string()), "{err}");
}
