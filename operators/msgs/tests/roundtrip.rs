//! Every message round-trips through Arrow, and every malformed field is an error naming it.

use std::sync::Arc;

use arrow::array::{ArrayRef, Float32Array, Int32Array};
use foresight_msgs::*;

fn header() -> Header {
    Header {
        stamp_ns: 1_234_567,
        episode: 2,
        step: 17,
    }
}

fn frame(depth: bool) -> CameraFrame {
    let (w, h) = (4u32, 3u32);
    let px = (w * h) as usize;
    CameraFrame {
        header: header(),
        camera: "corner".into(),
        width: w,
        height: h,
        rgb: (0..px * 3).map(|i| i as u8).collect::<Vec<_>>().into(),
        depth_m: depth.then(|| (0..px).map(|i| 0.5 + i as f32).collect::<Vec<_>>().into()),
        intrinsics: Intrinsics::from_fovy(w, h, 45.0),
        world_from_camera: std::array::from_fn(|i| i as f64 * 0.5),
    }
}

fn roundtrip<M: Message + PartialEq + std::fmt::Debug>(m: &M) {
    let (array, meta) = m.to_arrow();
    let back = M::from_arrow(&array, &meta).expect("decodes");
    assert_eq!(&back, m);
}

#[test]
fn all_messages_roundtrip() {
    roundtrip(&frame(true));
    roundtrip(&frame(false));
    roundtrip(&Proprio {
        header: header(),
        ee_pose: vec![0.1, 0.2, 0.3],
        gripper: 0.7,
    });
    roundtrip(&ActionChunk {
        header: header(),
        arm_dims: 3,
        values: (0..20).map(|i| i as f32 / 20.0).collect(),
    });
    roundtrip(&Tracks {
        header: header(),
        camera: "corner".into(),
        steps: 6,
        points: 5,
        uvz: (0..90).map(|i| i as f32).collect(),
        visible: (0..30).map(|i| i % 3 != 0).collect(),
    });
    roundtrip(&ObjectPoses {
        header: header(),
        names: vec!["obj".into(), "goal".into()],
        poses: (0..14).map(|i| i as f32).collect(),
    });
    for success in [None, Some(true), Some(false)] {
        roundtrip(&EpisodeEvent {
            header: header(),
            kind: if success.is_some() {
                EpisodeEventKind::End
            } else {
                EpisodeEventKind::Start
            },
            task: "pick-place-v3".into(),
            instruction: "pick the puck and place it at the goal".into(),
            success,
            placement: success.map(|_| Placement {
                seed: 1_000_017,
                object_init_m: [0.05, 0.7, 0.02],
                goal_m: [-0.1, 0.8, 0.2],
            }),
        });
    }
}

#[test]
fn decoding_does_not_copy_the_image() {
    let f = frame(true);
    let (array, meta) = f.to_arrow();
    let back = CameraFrame::from_arrow(&array, &meta).unwrap();
    assert_eq!(back.rgb.as_ptr(), f.rgb.as_ptr(), "rgb buffer was copied");
}

#[test]
fn wrong_image_size_names_the_field() {
    let (array, mut meta) = frame(true).to_arrow();
    meta.insert("width".into(), MetaValue::Int(5));
    let err = CameraFrame::from_arrow(&array, &meta).unwrap_err();
    assert_eq!(
        err,
        MsgError::WrongLength {
            msg: "CameraFrame",
            field: "rgb".into(),
            expected: 45,
            found: 36
        }
    );
}

#[test]
fn wrong_encoding_is_rejected_with_the_fix() {
    let (array, mut meta) = frame(true).to_arrow();
    meta.insert("encoding".into(), MetaValue::Str("bgr8".into()));
    let err = CameraFrame::from_arrow(&array, &meta)
        .unwrap_err()
        .to_string();
    assert!(err.contains("encoding") && err.contains("rgb8"), "{err}");
}

#[test]
fn missing_metadata_names_the_key() {
    let (array, mut meta) = frame(false).to_arrow();
    meta.remove("fx_px");
    let err = CameraFrame::from_arrow(&array, &meta).unwrap_err();
    assert!(
        matches!(err, MsgError::Missing { ref field, .. } if field == "fx_px"),
        "{err}"
    );
}

#[test]
fn wrong_payload_type_names_the_message() {
    let ints: ArrayRef = Arc::new(Int32Array::from(vec![1, 2, 3, 4]));
    let (_, meta) = Proprio {
        header: header(),
        ee_pose: vec![0.0; 3],
        gripper: 0.0,
    }
    .to_arrow();
    let err = Proprio::from_arrow(&ints, &meta).unwrap_err().to_string();
    assert!(
        err.starts_with("Proprio") && err.contains("Float32"),
        "{err}"
    );
}

#[test]
fn action_chunk_shape_and_nan_are_checked() {
    let chunk = ActionChunk {
        header: header(),
        arm_dims: 3,
        values: vec![0.0; 8],
    };
    let (array, mut meta) = chunk.to_arrow();
    meta.insert("steps".into(), MetaValue::Int(3));
    assert!(matches!(
        ActionChunk::from_arrow(&array, &meta),
        Err(MsgError::WrongLength {
            expected: 12,
            found: 8,
            ..
        })
    ));
    let nan: ArrayRef = Arc::new(Float32Array::from(vec![0.0, f32::NAN, 0.0, 0.0]));
    meta.insert("steps".into(), MetaValue::Int(1));
    let err = ActionChunk::from_arrow(&nan, &meta).unwrap_err();
    assert!(matches!(err, MsgError::Invalid { .. }), "{err}");
    assert_eq!(chunk.action(1), Some(&[0.0f32; 4][..]));
    assert_eq!(chunk.action(2), None);
}

#[test]
fn tracks_shape_is_checked() {
    let t = Tracks {
        header: header(),
        camera: "corner".into(),
        steps: 2,
        points: 2,
        uvz: vec![0.0; 12],
        visible: vec![true; 4],
    };
    let (array, mut meta) = t.to_arrow();
    meta.insert("points".into(), MetaValue::Int(3));
    let err = Tracks::from_arrow(&array, &meta).unwrap_err();
    assert!(
        matches!(err, MsgError::WrongLength { ref field, .. } if field == "uvz"),
        "{err}"
    );
}

#[test]
fn schema_version_mismatch_is_an_error() {
    let (array, mut meta) = frame(false).to_arrow();
    meta.insert("schema_version".into(), MetaValue::Int(99));
    let err = CameraFrame::from_arrow(&array, &meta)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("schema_version") && err.contains("99"),
        "{err}"
    );
}

#[test]
fn intrinsics_from_fovy_match_the_pinhole_formula() {
    let k = Intrinsics::from_fovy(128, 128, 90.0);
    assert!((k.fx_px - 64.0).abs() < 1e-9);
    assert_eq!((k.cx_px, k.cy_px), (64.0, 64.0));
}
