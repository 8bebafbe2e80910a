//! The closed-loop harness (`foresight eval`) on the shipped checkpoint: a
//! property test of the harness, not a success-rate assertion.

mod common;

use foresight::eval::{EvalArgs, run};
use foresight::eval_report::EvalInfo;
use foresight::tasks::Selection;
use foresight_msgs::{CameraFrame, EpisodeEvent, EpisodeEventKind};
use foresight_recording::Session;

const TASK: &str = "drawer-open-v3";
const MAX_STEPS: i64 = 40;
/// The node binaries `dataflows/eval.yml` runs.
const NODES: [&str; 5] = [
    "depth-annotator",
    "policy",
    "actuator",
    "recorder",
    "viewer",
];

fn args(out: &std::path::Path) -> EvalArgs {
    let root = common::root();
    EvalArgs {
        checkpoint: root.join("recordings/policy-small"),
        select: Selection {
            tasks: vec![TASK.into()],
            episodes: 2,
            seed: 0,
        },
        stream: "eval".into(),
        out: out.to_path_buf(),
        max_steps: MAX_STEPS as usize,
        record: 1,
        models: root.join("models"),
        cameras: "corner,gripperPOV".into(),
        execution: "receding".into(),
    }
}

fn eval_info(out: &std::path::Path) -> EvalInfo {
    let path = run(&args(out)).unwrap();
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn eval_writes_eval_json_ends_episodes_by_the_protocol_and_records_the_first() {
    common::require_binaries(&NODES);
    let dir = tempfile::tempdir().unwrap();
    let info = eval_info(dir.path());
    assert_eq!(info.per_episode.len(), 2);
    let t = &info.per_task[TASK];
    assert_eq!(t.rate.n, 2);
    assert!(t.rate.ci_low <= t.rate.pc_success && t.rate.pc_success <= t.rate.ci_high);
    for (i, e) in info.per_episode.iter().enumerate() {
        assert_eq!((e.task.as_str(), e.episode), (TASK, i as i64));
        // The evaluation stream, one seed per episode.
        assert_eq!(e.seed, 2_000_000 + i as i64);
        // An episode ends at its first success or at --max-steps, never elsewhere.
        if e.success {
            assert_eq!(e.first_success_step, Some(e.steps), "{e:?}");
        } else {
            assert_eq!((e.steps, e.first_success_step), (MAX_STEPS, None), "{e:?}");
        }
        assert!(e.wall_s > 0.0);
    }
    // The first episode is recorded whole (two cameras a step), the second not at all.
    let task_dir = dir.path().join(TASK);
    let s = Session::open_intact(task_dir.join("session.mcap")).unwrap();
    let frames: Vec<CameraFrame> = common::decode_topic(&s, "frames");
    assert!(frames.iter().all(|f| f.header.episode == 0));
    let first = &info.per_episode[0];
    // One observation per step taken, plus the final one unless the episode ended.
    let observed = frames.len() as i64 / 2;
    assert!(
        observed == first.steps || observed == first.steps + 1,
        "{observed} vs {first:?}"
    );
    let events: Vec<EpisodeEvent> = common::decode_topic(&s, "episode");
    let end = events
        .iter()
        .find(|e| e.kind == EpisodeEventKind::End)
        .unwrap();
    assert_eq!(end.success, Some(first.success));
    assert_eq!(end.placement.as_ref().unwrap().seed, first.seed);
    assert!(s.topic("action").count() as i64 >= first.steps);
    common::check_rrd_size(&task_dir.join("session.rrd"), 100_000);
    // A finished task is not run again: a second call only re-reads its results.
    let again = eval_info(dir.path());
    assert_eq!(again.per_episode, info.per_episode);
}

#[test]
fn the_same_seeds_give_the_same_outcomes() {
    common::require_binaries(&NODES);
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (x, y) = (eval_info(a.path()), eval_info(b.path()));
    let outcome = |i: &EvalInfo| -> Vec<(i64, bool, i64, Vec<f64>)> {
        i.per_episode
            .iter()
            .map(|e| (e.seed, e.success, e.steps, e.object_init_m.clone()))
            .collect()
    };
    assert_eq!(outcome(&x), outcome(&y));
}

#[test]
fn a_missing_checkpoint_or_encoder_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = args(dir.path());
    a.checkpoint = dir.path().join("no-such-checkpoint");
    let err = format!("{:#}", run(&a).unwrap_err());
    assert!(err.contains("no-such-checkpoint"), "{err}");
    let mut a = args(dir.path());
    a.models = dir.path().to_path_buf();
    let err = format!("{:#}", run(&a).unwrap_err());
    assert!(
        err.contains("efficientnet") || err.contains("MiniLM"),
        "{err}"
    );
    let mut a = args(dir.path());
    a.select.tasks = vec!["drawer-opne-v3".into()];
    let err = format!("{:#}", run(&a).unwrap_err());
    assert!(
        err.contains("drawer-opne-v3") && err.contains("drawer-open-v3"),
        "{err}"
    );
}
