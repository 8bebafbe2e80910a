//! The Python nodes' message encoding (`operators/msgs/python/foresight_msgs.py`)
//! decodes with the Rust decoders, message by message and field by field.

mod common;

use std::path::Path;

use foresight_msgs::*;
use foresight_recording::payload;

fn decode<M: Message>(dir: &Path, name: &str) -> M {
    let bytes = std::fs::read(dir.join(format!("{name}.fsa"))).unwrap();
    let (array, meta) = payload::decode(&bytes).unwrap();
    M::from_arrow(&array, &meta).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn every_message_python_encodes_decodes_in_rust() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().to_string_lossy().into_owned();
    common::venv_python("operators/msgs/python", "write_samples.py", &[&path]);
    let header = Header {
        stamp_ns: 123_456_789,
        episode: 3,
        step: 17,
    };

    let f: CameraFrame = decode(dir.path(), "CameraFrame");
    assert_eq!(
        (f.header, f.camera.as_str(), f.width, f.height),
        (header, "corner", 6, 4)
    );
    assert_eq!(f.rgb.to_vec(), (0..72u8).collect::<Vec<_>>());
    let d = f.depth_m.as_ref().unwrap();
    assert!((d[0] - 0.5).abs() < 1e-6 && (d[23] - 2.0).abs() < 1e-6);
    assert_eq!((f.intrinsics.fx_px, f.intrinsics.cy_px), (5.0, 2.0));
    assert_eq!(f.world_from_camera[3], 0.1);
    assert_eq!(f.world_from_camera[11], 1.5);
    let g: CameraFrame = decode(dir.path(), "CameraFrameNoDepth");
    assert!(g.depth_m.is_none());

    let p: Proprio = decode(dir.path(), "Proprio");
    assert_eq!(
        (p.header, p.ee_pose.clone(), p.gripper),
        (header, vec![0.1, 0.6, 0.2], 0.75)
    );

    let o: ObjectPoses = decode(dir.path(), "ObjectPoses");
    assert_eq!(o.names, ["obj", "goal"]);
    assert_eq!(o.poses.len(), 14);
    assert_eq!(o.poses[7..10], [0.1, 0.8, 0.2]);

    let a: ActionChunk = decode(dir.path(), "ActionChunk");
    assert_eq!((a.arm_dims, a.steps()), (3, 2));
    assert_eq!(a.action(0).unwrap(), [0.5, -0.5, 0.25, 1.0]);
    assert_eq!(a.action(1).unwrap(), [0.0, 0.0, 0.0, -1.0]);

    let s: EpisodeEvent = decode(dir.path(), "EpisodeStart");
    assert_eq!(
        (s.kind, s.task.as_str(), s.success),
        (EpisodeEventKind::Start, "pick-place-v3", None)
    );
    let placement = s.placement.unwrap();
    assert_eq!(placement.seed, 2_000_003);
    assert_eq!(placement.goal_m, [0.1, 0.8, 0.2]);
    let e: EpisodeEvent = decode(dir.path(), "EpisodeEnd");
    assert_eq!(
        (e.kind, e.success, e.placement),
        (EpisodeEventKind::End, Some(true), None)
    );
}
