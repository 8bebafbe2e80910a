//! End to end: `dataflows/foresight.yml`, the policy with `--foresight`, records and
//! draws the aux heads' predictions at every step of the bundled session.

mod common;

use std::time::Duration;

use foresight_msgs::{CameraFrame, Tracks};
use foresight_recording::Session;

#[test]
fn the_foresight_graph_records_and_draws_every_steps_predictions() {
    common::require_binaries(&["camera", "depth-annotator", "policy", "recorder", "viewer"]);
    let dir = tempfile::tempdir().unwrap();
    let (out, rrd, report) = (
        dir.path().join("foresight.mcap"),
        dir.path().join("foresight.rrd"),
        dir.path().join("policy.json"),
    );
    let root = common::root();
    let abs = |s: &str| s.replace("../", &format!("{}/", root.display()));
    let doc = common::rewrite("dataflows/foresight.yml", |id, node| {
        let path = |p: &std::path::Path| p.to_string_lossy().into_owned();
        match id {
            "camera" => common::replace_arg(node, "../recordings/", &abs("../recordings/")),
            "policy" => {
                common::replace_arg(node, "../recordings/", &abs("../recordings/"));
                common::replace_arg(node, "--models ../models", &abs("--models ../models"));
                common::replace_arg(node, "../out/policy-foresight.json", &path(&report));
            }
            "recorder" => common::replace_arg(node, "../out/foresight.mcap", &path(&out)),
            "viewer" => common::replace_arg(node, "../out/foresight.rrd", &path(&rrd)),
            _ => {}
        }
    });
    common::run(&doc, dir.path(), Duration::from_secs(300));
    let s = Session::open_intact(&out).unwrap();
    let steps = 177;
    // Per step and camera: the `_now` frame and the `_future` prediction.
    let frames: Vec<CameraFrame> = common::decode_topic(&s, "foresight_frames");
    assert_eq!(frames.len(), steps * 4);
    let names: Vec<&str> = frames[..4].iter().map(|f| f.camera.as_str()).collect();
    assert_eq!(
        names,
        [
            "corner_now",
            "corner_future",
            "gripperPOV_now",
            "gripperPOV_future"
        ]
    );
    assert!(
        frames.iter().all(|f| f.depth_m.is_some()),
        "3d predicts depth"
    );
    let tracks: Vec<Tracks> = common::decode_topic(&s, "foresight_tracks");
    assert_eq!(tracks.len(), steps);
    assert!(tracks.iter().all(|t| t.camera == "corner_now"));
    // The policy still answered every step, as well as in the default graph.
    common::assert_policy_report(&report, steps);
    common::check_rrd(&rrd);
}
