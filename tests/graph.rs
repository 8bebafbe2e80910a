//! End to end: the real default graph (`dataflow.yml`) on the bundled session.

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use foresight_msgs::Tracks;
use foresight_recording::Session;

const BUNDLED: &str = "recordings/pick-place-v3.mcap";

fn lossless_by_topic(s: &Session) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut map: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for m in s.messages.iter().filter(|m| m.is_lossless()) {
        map.entry(m.topic.clone()).or_default().push(m.data.clone());
    }
    map
}

/// The tracks of a session, decoded.
fn tracks_of(s: &Session) -> Vec<Tracks> {
    common::decode_topic(s, "tracks")
}

/// Tracks the graph must emit for a session: one per step with L - 1 successors.
fn expected_tracks(s: &Session) -> usize {
    s.info
        .episodes
        .iter()
        .map(|e| e.steps.unwrap() as usize - 5)
        .sum()
}

/// Whether some visible point travels more than a pixel over the 6 frames.
fn some_point_moves(tracks: &[Tracks]) -> bool {
    tracks.iter().any(|t| {
        (0..t.points).any(|p| {
            let ([u0, v0, _], [u5, v5, _]) = (t.at(0, p), t.at(5, p));
            t.visible[5 * t.points + p] && (u5 - u0).hypot(v5 - v0) > 1.0
        })
    })
}

#[test]
fn default_graph_replays_the_bundled_session_losslessly_and_tracks_it() {
    common::require_binaries(&common::DEFAULT_GRAPH_NODES);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("annotated.mcap");
    let rrd = dir.path().join("session.rrd");
    let report = dir.path().join("policy.json");
    let root = common::root();
    let doc = common::default_graph(&out, &rrd, &report);
    let log = common::run(&doc, dir.path(), Duration::from_secs(240));
    assert!(
        log.contains("camera: replayed"),
        "the camera did not finish:\n{log}"
    );

    let original = Session::open_intact(root.join(BUNDLED)).unwrap();
    let replayed = Session::open_intact(&out).unwrap();
    let (a, b) = (lossless_by_topic(&original), lossless_by_topic(&replayed));
    // Every recorded topic comes back byte for byte (depth is already clean, so the
    // annotator forwards frames unchanged).
    for (topic, payloads) in &a {
        let got = b
            .get(topic)
            .unwrap_or_else(|| panic!("topic `{topic}` missing from the replay"));
        assert_eq!(got.len(), payloads.len(), "`{topic}`: message count");
        if let Some(i) = payloads.iter().zip(got).position(|(x, y)| x != y) {
            panic!("`{topic}`: message {i} differs from the original");
        }
    }
    assert_eq!(replayed.info.episodes, original.info.episodes);
    assert_eq!(replayed.info.cameras, original.info.cameras);

    // Tracks: one per corner frame that has L-1 successors in its episode.
    let tracks = tracks_of(&replayed);
    assert_eq!(
        tracks.len(),
        expected_tracks(&original),
        "tracks per episode = steps - (L - 1)"
    );
    for t in &tracks {
        assert_eq!((t.steps, t.camera.as_str()), (6, "corner"));
        assert_eq!(t.points, 15 * 15, "8 px grid with a 4 px margin on 128 px");
        // Visible points have metric depth inside the workspace.
        for p in 0..t.points {
            for l in 0..t.steps {
                if t.visible[l * t.points + p] {
                    let z = t.at(l, p)[2];
                    assert!(z > 0.05 && z < 10.0, "depth {z} m");
                }
            }
        }
    }
    // The arm moves: some tracked points travel more than a pixel over 6 frames.
    assert!(some_point_moves(&tracks), "no tracked point moved");
    common::check_rrd(&rrd);
    // The shipped policy answered every step, and its actions are closer to the
    // recorded expert's than sending zeros would be.
    assert_eq!(replayed.topic("policy_action").count(), 177);
    assert_eq!(replayed.topic("policy_chunk").count(), 177);
    common::assert_policy_report(&report, 177);
    assert!(log.contains("policy: offline action error"), "{log}");
    // Foxglove channels are there for viewers.
    for topic in [
        "/corner/rgb",
        "/corner/depth",
        "/gripperPOV/rgb",
        "/corner/calibration",
    ] {
        assert_eq!(replayed.topic(topic).count(), 177, "{topic}");
    }
}

#[test]
fn the_gt_tracks_ablation_swaps_only_the_tracker() {
    common::require_binaries(&["camera", "depth-annotator", "tracker", "recorder", "viewer"]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gt.mcap");
    let root = common::root();
    let doc = common::rewrite("dataflows/gt-tracks.yml", |id, node| match id {
        "camera" => common::replace_arg(
            node,
            "../recordings/",
            &format!("{}/recordings/", root.display()),
        ),
        "recorder" => common::replace_arg(node, "../out/annotated-gt.mcap", &out.to_string_lossy()),
        "viewer" => common::replace_arg(
            node,
            "../out/session-gt.rrd",
            &dir.path().join("gt.rrd").to_string_lossy(),
        ),
        _ => {}
    });
    common::run(&doc, dir.path(), Duration::from_secs(240));
    let original = Session::open_intact(root.join(BUNDLED)).unwrap();
    let s = Session::open_intact(&out).unwrap();
    let tracks = tracks_of(&s);
    assert_eq!(tracks.len(), expected_tracks(&original));
    // Ground truth moves the points on the puck while the arm carries it.
    assert!(some_point_moves(&tracks), "no ground-truth point moved");
    // Everything but the tracks is the same as the original.
    let (a, b) = (lossless_by_topic(&original), lossless_by_topic(&s));
    for (topic, payloads) in &a {
        assert_eq!(b.get(topic), Some(payloads), "`{topic}` differs");
    }
}
