//! End to end: `dataflows/collect.yml` records real Meta-World expert episodes.

mod common;

use std::time::Duration;

use foresight_msgs::{CameraFrame, EpisodeEvent, EpisodeEventKind, Message, Proprio};
use foresight_recording::Session;

/// Collect `episodes` of `task` into a temporary session and read it back.
fn collect(task: &str, episodes: usize) -> (Session, tempfile::TempDir) {
    common::require_binaries(&["actuator", "recorder"]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("collected.mcap");
    let doc = common::rewrite("dataflows/collect.yml", |id, node| match id {
        "sim" => {
            common::set_env(node, "TASK", task);
            common::set_env(node, "EPISODES", &episodes.to_string());
        }
        "expert" => common::set_env(node, "TASK", task),
        "recorder" => common::replace_arg(
            node,
            "../recordings/pick-place-v3.mcap",
            &out.to_string_lossy(),
        ),
        _ => {}
    });
    common::run(&doc, dir.path(), Duration::from_secs(300));
    (Session::open_intact(&out).unwrap(), dir)
}

#[test]
fn the_expert_solves_the_three_tasks_and_every_step_is_recorded() {
    for task in ["pick-place-v3", "drawer-open-v3", "door-open-v3"] {
        let (s, _dir) = collect(task, 2);
        assert_eq!(s.info.episodes.len(), 2, "{task}");
        assert_eq!(
            s.info.success_rate(),
            Some(1.0),
            "{task}: {:?}",
            s.info.episodes
        );
        let steps: i64 = s.info.episodes.iter().map(|e| e.steps.unwrap()).sum();
        // One observation per step: two camera frames, proprio, poses, state; one action.
        assert_eq!(s.topic("frames").count() as i64, 2 * steps, "{task}");
        for topic in ["proprio", "object_poses", "state", "action"] {
            assert_eq!(s.topic(topic).count() as i64, steps, "{task}: {topic}");
        }
        let events: Vec<EpisodeEvent> = s
            .topic("episode")
            .map(|m| {
                let (a, meta) = m.decode().unwrap();
                EpisodeEvent::from_arrow(&a, &meta).unwrap()
            })
            .collect();
        assert_eq!(
            events
                .iter()
                .filter(|e| e.kind == EpisodeEventKind::End)
                .count(),
            2
        );
        assert!(
            events
                .iter()
                .all(|e| e.task == task && !e.instruction.is_empty())
        );
        // Every event carries its episode's seed (collection stream, SEED 0) and a
        // placement inside the workspace.
        for e in &events {
            let p = e
                .placement
                .as_ref()
                .expect("episode event without its seed");
            assert_eq!(p.seed, e.header.episode, "{task}");
            assert!(
                p.object_init_m
                    .iter()
                    .chain(&p.goal_m)
                    .all(|v| v.abs() < 2.0)
            );
        }
        // Frames are upright RGB-D with the pinhole of DESIGN.md.
        let (a, meta) = s.topic("frames").next().unwrap().decode().unwrap();
        let f = CameraFrame::from_arrow(&a, &meta).unwrap();
        assert_eq!((f.width, f.height, f.camera.as_str()), (128, 128, "corner"));
        let expected_f = 64.0 / (22.5f64).to_radians().tan();
        assert!((f.intrinsics.fx_px - expected_f).abs() < 1e-6);
        let depth = f.depth_m.as_ref().unwrap();
        let valid: Vec<f32> = depth.iter().copied().filter(|d| *d > 0.0).collect();
        assert!(
            valid.len() > depth.len() / 2,
            "{task}: too little valid depth"
        );
        assert!(valid.iter().all(|d| *d > 0.1 && *d < 10.0));
        // Upright and consistent with its pose: image "down" points down in the
        // world, and unprojected pixels put the table top (most of the view) at
        // world z = 0, which an image turned 180 degrees against its pose does not.
        let r = f.world_from_camera;
        assert!(
            r[9] < 0.0,
            "{task}: camera y axis points up in the world: {r:?}"
        );
        let k = f.intrinsics;
        let median_world_z = |flip: bool| {
            let mut zs = Vec::new();
            for v in (0..128usize).step_by(2) {
                for u in (0..128usize).step_by(2) {
                    let (su, sv) = if flip { (127 - u, 127 - v) } else { (u, v) };
                    let Some(z) = f.depth_at(su, sv) else {
                        continue;
                    };
                    let z = z as f64;
                    let (x, y) = (
                        (u as f64 - k.cx_px) * z / k.fx_px,
                        (v as f64 - k.cy_px) * z / k.fy_px,
                    );
                    zs.push(r[8] * x + r[9] * y + r[10] * z + r[11]);
                }
            }
            zs.sort_by(f64::total_cmp);
            zs[zs.len() / 2]
        };
        let (upright, turned) = (median_world_z(false), median_world_z(true));
        assert!(
            upright.abs() < 0.08 && turned.abs() > 0.2,
            "{task}: median world z {upright} m upright, {turned} m turned"
        );
        // Proprio holds the hand position and gripper.
        let (a, meta) = s.topic("proprio").next().unwrap().decode().unwrap();
        let p = Proprio::from_arrow(&a, &meta).unwrap();
        assert_eq!(p.ee_pose.len(), 3);
    }
}
