//! Tests of [`Runner`](super::Runner) on the shipped checkpoint and the bundled session.

use super::*;
use foresight_dataset::episodes;
use foresight_msgs::EpisodeEventKind;
use foresight_recording::Session;

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn runner() -> Runner {
    let cams = vec!["corner".to_string(), "gripperPOV".to_string()];
    Runner::load(
        &root().join("recordings/policy-small"),
        &root().join("models"),
        cams,
    )
    .expect("shipped checkpoint and models/ (scripts/setup.sh)")
}

/// The start event of a recorded episode (its instruction).
fn start_of(ep: &foresight_dataset::Episode) -> EpisodeEvent {
    EpisodeEvent {
        header: Header {
            stamp_ns: 0,
            episode: ep.index,
            step: 0,
        },
        kind: EpisodeEventKind::Start,
        task: ep.task.clone(),
        instruction: ep.instruction.clone(),
        success: None,
        placement: None,
    }
}

#[test]
fn inputs_in_any_order_give_the_same_actions_and_bad_frames_are_errors() {
    let session = Session::open(root().join("recordings/pick-place-v3.mcap")).unwrap();
    let ep = episodes(&session).unwrap().remove(0);
    let steps = &ep.steps[..12];
    let event = start_of(&ep);
    // In order: instruction first, each step's frames then proprio.
    let mut a = runner();
    let mut in_order = a.episode(&event).unwrap();
    for s in steps {
        for f in s.frames.values() {
            in_order.extend(a.frame(f).unwrap());
        }
        in_order.extend(a.proprio(&s.proprio).unwrap());
    }
    // Proprio first, frames backwards per step, the instruction last.
    let mut b = runner();
    let mut shuffled = Vec::new();
    for s in steps {
        shuffled.extend(b.proprio(&s.proprio).unwrap());
    }
    for s in steps {
        for f in s.frames.values().rev() {
            shuffled.extend(b.frame(f).unwrap());
        }
    }
    assert!(shuffled.is_empty(), "no action before the instruction");
    shuffled.extend(b.episode(&event).unwrap());
    assert_eq!(in_order.len(), steps.len());
    assert_eq!(shuffled.len(), steps.len());
    for (x, y) in in_order.iter().zip(&shuffled) {
        assert_eq!(x.chunk.header, y.chunk.header);
        assert_eq!(x.chunk.values, y.chunk.values);
        assert_eq!(x.chunk.steps(), 5);
    }
    // Non-finite proprio is refused, and the runner goes on.
    let mut nan = steps[0].proprio.clone();
    nan.ee_pose[1] = f32::NAN;
    let err = a.proprio(&nan).unwrap_err().to_string();
    assert!(err.contains("proprio") && err.contains("NaN"), "{err}");
    // A frame whose buffer does not match its size is an error naming the camera.
    let mut bad = steps[0].frames["corner"].clone();
    bad.rgb = bad.rgb.slice(0, 100);
    let err = a.frame(&bad).unwrap_err().to_string();
    assert!(err.contains("corner") && err.contains("rgb"), "{err}");
}

fn mean_abs(a: &[u8], b: &[u8]) -> f64 {
    let sum: u64 = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y) as u64).sum();
    sum as f64 / a.len() as f64
}

#[test]
fn foresight_keeps_the_actions_and_predicts_the_future_frame() {
    let session = Session::open(root().join("recordings/pick-place-v3.mcap")).unwrap();
    let ep = episodes(&session).unwrap().remove(0);
    let event = start_of(&ep);
    let (mut plain, mut seeing) = (runner(), runner());
    seeing.set_foresight(true);
    let cfg = seeing.config().clone();
    let side = cfg.image_size;
    plain.episode(&event).unwrap();
    seeing.episode(&event).unwrap();
    let n = 16;
    let (mut ours, mut flat) = (0.0, 0.0);
    for (i, s) in ep.steps[..n].iter().enumerate() {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for f in s.frames.values() {
            a.extend(plain.frame(f).unwrap());
            b.extend(seeing.frame(f).unwrap());
        }
        a.extend(plain.proprio(&s.proprio).unwrap());
        b.extend(seeing.proprio(&s.proprio).unwrap());
        let (a, b) = (&a[0], &b[0]);
        assert!(a.foresight.is_none());
        for (x, y) in a.chunk.values.iter().zip(&b.chunk.values) {
            assert!(
                (x - y).abs() < 1e-4,
                "step {i}: action {x} vs {y} with foresight"
            );
        }
        let f = b.foresight.as_ref().unwrap();
        let names: Vec<&str> = f.frames.iter().map(|f| f.camera.as_str()).collect();
        assert_eq!(
            names,
            [
                "corner_now",
                "corner_future",
                "gripperPOV_now",
                "gripperPOV_future"
            ]
        );
        for fr in &f.frames {
            assert_eq!((fr.width as usize, fr.height as usize), (side, side));
            assert_eq!(fr.rgb.len(), side * side * 3);
            let d = fr.depth_m.as_ref().unwrap();
            assert!(d.iter().all(|z| z.is_finite()), "{}: depth", fr.camera);
        }
        let t = f.tracks.as_ref().unwrap();
        assert_eq!((t.steps, t.points), (cfg.flow_steps, cfg.flow_points));
        assert_eq!(t.camera, "corner_now");
        // The predicted future against the recorded frame S steps on, and against
        // the same frame predicted as flat patches (each patch its current mean).
        let truth = &ep.steps[i + cfg.future_shift].frames["corner"];
        let truth = resize_rgb8(&truth.rgb, truth.width, truth.height, side as u32).unwrap();
        let now = &f.frames[0].rgb;
        let p = cfg.decoder.patch_size;
        let mut flat_img = vec![0u8; now.len()];
        for (py, px) in (0..side / p).flat_map(|y| (0..side / p).map(move |x| (y, x))) {
            for c in 0..3 {
                let idx = |r: usize, q: usize| ((py * p + r) * side + px * p + q) * 3 + c;
                let pix = (0..p).flat_map(|r| (0..p).map(move |q| (r, q)));
                let mean =
                    pix.clone().map(|(r, q)| now[idx(r, q)] as f64).sum::<f64>() / (p * p) as f64;
                pix.for_each(|(r, q)| flat_img[idx(r, q)] = mean.round() as u8);
            }
        }
        ours += mean_abs(&f.frames[1].rgb, &truth);
        flat += mean_abs(&flat_img, &truth);
    }
    eprintln!(
        "future RGB mean abs error over {n} steps: {:.2} predicted, {:.2} flat patches",
        ours / n as f64,
        flat / n as f64
    );
    assert!(
        ours < flat,
        "the future head is no better than flat patches"
    );
}
