//! The trackers follow synthetic motions whose answer is known.

use foresight_msgs::{CameraFrame, Header, Intrinsics, ObjectPoses};
use foresight_tracking::*;

const W: u32 = 96;
const H: u32 = 80;

/// A smooth, richly textured intensity pattern.
fn texture(x: f32, y: f32) -> f32 {
    128.0
        + 40.0 * (0.31 * x + 0.23 * y).sin()
        + 30.0 * (0.17 * x - 0.41 * y + 0.5).sin()
        + 25.0 * (0.53 * x + 0.07 * y + 1.0).cos()
}

/// Frame `t` of the texture shifted by `t * shift` px, over a slanted depth plane
/// that recedes by `dz_m` per frame.
fn frame(t: usize, shift: (f32, f32), dz_m: f32) -> CameraFrame {
    let mut rgb = Vec::with_capacity((W * H * 3) as usize);
    let mut depth = Vec::with_capacity((W * H) as usize);
    for v in 0..H {
        for u in 0..W {
            let (x, y) = (u as f32 - shift.0 * t as f32, v as f32 - shift.1 * t as f32);
            let g = texture(x, y).clamp(0.0, 255.0).round() as u8;
            rgb.extend_from_slice(&[g, g, g]);
            depth.push(1.0 + 0.002 * u as f32 + dz_m * t as f32);
        }
    }
    CameraFrame {
        header: Header {
            stamp_ns: t as i64,
            episode: 0,
            step: t as i64,
        },
        camera: "synthetic".into(),
        width: W,
        height: H,
        rgb: rgb.into(),
        depth_m: Some(depth.into()),
        intrinsics: Intrinsics::from_fovy(W, H, 45.0),
        world_from_camera: [
            1.0, 0., 0., 0., 0., 1.0, 0., 0., 0., 0., 1.0, 0., 0., 0., 0., 1.0,
        ],
    }
}

#[test]
fn lk_follows_a_known_subpixel_shift_and_depth_change() {
    let shift = (0.7f32, -0.4f32);
    let dz = 0.02f32;
    let cfg = LkConfig {
        steps: 6,
        grid_step_px: 8,
        margin_px: 12,
        ..LkConfig::default()
    };
    let mut tracker = LkTracker::new(cfg).unwrap();
    let mut emitted = Vec::new();
    for t in 0..9 {
        if let Some(tr) = tracker.push(&frame(t, shift, dz)).unwrap() {
            emitted.push(tr);
        }
    }
    // Tracks lag by L-1 frames: frames 0..=3 start tracks that end in frames 5..=8.
    assert_eq!(emitted.len(), 4);
    assert_eq!(emitted[0].header.step, 0);
    let tr = &emitted[0];
    assert_eq!((tr.steps, tr.points), (6, tr.points));
    assert!(tr.points > 40);
    let (mut worst_px, mut worst_m, mut visible) = (0.0f32, 0.0f32, 0);
    for p in 0..tr.points {
        let [u0, v0, _] = tr.at(0, p);
        for l in 0..tr.steps {
            if !tr.visible[l * tr.points + p] {
                continue;
            }
            visible += 1;
            let [u, v, z] = tr.at(l, p);
            let (eu, ev) = (u0 + shift.0 * l as f32, v0 + shift.1 * l as f32);
            worst_px = worst_px.max((u - eu).hypot(v - ev));
            let ez = 1.0 + 0.002 * eu + dz * l as f32;
            worst_m = worst_m.max((z - ez).abs());
        }
    }
    assert!(
        visible as f32 > 0.95 * (tr.points * tr.steps) as f32,
        "only {visible} visible"
    );
    // Stated bounds: 0.1 px in the image, 2 mm in depth (nearest-pixel lookup on a 2 mm/px slope).
    assert!(worst_px < 0.1, "worst position error {worst_px} px");
    assert!(worst_m < 0.002, "worst depth error {worst_m} m");
}

#[test]
fn lk_does_not_track_across_episodes_and_rejects_a_size_change() {
    let mut tracker = LkTracker::new(LkConfig {
        steps: 3,
        ..LkConfig::default()
    })
    .unwrap();
    tracker.push(&frame(0, (0.5, 0.0), 0.0)).unwrap();
    tracker.push(&frame(1, (0.5, 0.0), 0.0)).unwrap();
    let mut next = frame(2, (0.5, 0.0), 0.0);
    next.header.episode = 1;
    assert_eq!(
        tracker.push(&next).unwrap(),
        None,
        "a track spanned an episode boundary"
    );
    let mut small = frame(3, (0.5, 0.0), 0.0);
    small.header.episode = 1;
    small.width = 48;
    small.height = 160;
    let err = tracker.push(&small).unwrap_err();
    assert!(matches!(err, TrackError::SizeChanged { .. }), "{err}");
    assert!(
        LkTracker::new(LkConfig {
            window_px: 4,
            ..LkConfig::default()
        })
        .is_err()
    );
}

#[test]
fn gt_moves_attached_points_with_their_body_and_keeps_the_rest() {
    // A fronto-parallel plane 1 m away, one body at the optical axis moving 1 cm/frame in x.
    let mut tracker = GtTracker::new(GtConfig {
        steps: 4,
        attach_radius_m: 0.1,
        ..GtConfig::default()
    })
    .unwrap();
    let mut out = None;
    for t in 0..4 {
        let mut f = frame(t, (0.0, 0.0), 0.0);
        f.depth_m = Some(vec![1.0f32; (W * H) as usize].into());
        let poses = ObjectPoses {
            header: f.header,
            names: vec!["obj".into()],
            poses: vec![0.01 * t as f32, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        };
        out = tracker.push(&f, &poses).unwrap();
    }
    let tr = out.expect("a track after L frames");
    let k = Intrinsics::from_fovy(W, H, 45.0);
    let px_per_step = (k.fx_px * 0.01) as f32;
    let (mut moved, mut still) = (0, 0);
    for p in 0..tr.points {
        let [u0, v0, z0] = tr.at(0, p);
        let x = (u0 - k.cx_px as f32) * z0 / k.fx_px as f32;
        let y = (v0 - k.cy_px as f32) * z0 / k.fy_px as f32;
        let attached = (x * x + y * y).sqrt() <= 0.1;
        let [u3, v3, z3] = tr.at(3, p);
        let expected = if attached { 3.0 * px_per_step } else { 0.0 };
        assert!(
            (u3 - u0 - expected).abs() < 1e-3,
            "point {p}: moved {} px, expected {expected}",
            u3 - u0
        );
        assert!((v3 - v0).abs() < 1e-4 && (z3 - 1.0).abs() < 1e-5);
        if attached { moved += 1 } else { still += 1 }
    }
    assert!(moved > 0 && still > 0);
}
