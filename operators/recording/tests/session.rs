//! Sessions round-trip, re-record byte for byte, and survive truncation and corruption.

use foresight_msgs::*;
use foresight_recording::*;
use foxglove::messages::RawImage;
use prost::Message as _;

fn frame(step: i64, camera: &str) -> CameraFrame {
    let (w, h) = (32u32, 24u32);
    let px = (w * h) as usize;
    CameraFrame {
        header: Header {
            stamp_ns: step * 12_500_000,
            episode: 0,
            step,
        },
        camera: camera.into(),
        width: w,
        height: h,
        // Pseudo-random bytes so compression cannot hide a lost chunk.
        rgb: (0..px * 3)
            .map(|i| ((i as u64 * 2654435761 + step as u64 * 97) >> 7) as u8)
            .collect::<Vec<_>>()
            .into(),
        depth_m: Some(
            (0..px)
                .map(|i| 0.5 + (i % 97) as f32 * 0.01 + step as f32)
                .collect::<Vec<_>>()
                .into(),
        ),
        intrinsics: Intrinsics::from_fovy(w, h, 45.0),
        world_from_camera: std::array::from_fn(|i| if i % 5 == 0 { 1.0 } else { 0.0 }),
    }
}

fn event(kind: EpisodeEventKind, step: i64, success: Option<bool>) -> EpisodeEvent {
    EpisodeEvent {
        header: Header {
            stamp_ns: step * 12_500_000,
            episode: 0,
            step,
        },
        kind,
        task: "pick-place-v3".into(),
        instruction: "pick up the puck".into(),
        success,
        placement: None,
    }
}

fn write_session(
    path: &std::path::Path,
    steps: i64,
    finish: bool,
    chunk: u64,
) -> Vec<(String, Vec<u8>)> {
    let mut w = SessionWriter::create(
        path,
        WriterOptions {
            chunk_size_bytes: chunk,
            ..Default::default()
        },
    )
    .unwrap();
    let mut sent = Vec::new();
    let mut put = |w: &mut SessionWriter,
                   topic: &str,
                   (array, meta): (arrow::array::ArrayRef, Meta),
                   t: i64| {
        w.write(topic, &array, &meta, t as u64).unwrap();
        sent.push((topic.to_string(), payload::encode(&array, &meta).unwrap()));
    };
    put(
        &mut w,
        "episode",
        event(EpisodeEventKind::Start, 0, None).to_arrow(),
        0,
    );
    for step in 0..steps {
        put(
            &mut w,
            "frames",
            frame(step, "corner").to_arrow(),
            step * 10,
        );
        put(
            &mut w,
            "frames",
            frame(step, "gripperPOV").to_arrow(),
            step * 10 + 1,
        );
        let p = Proprio {
            header: Header {
                stamp_ns: step,
                episode: 0,
                step,
            },
            ee_pose: vec![0.1, 0.2, step as f32],
            gripper: 1.0,
        };
        put(&mut w, "proprio", p.to_arrow(), step * 10 + 2);
    }
    put(
        &mut w,
        "episode",
        event(EpisodeEventKind::End, steps, Some(true)).to_arrow(),
        steps * 10,
    );
    if finish {
        let stats = w.finish().unwrap();
        assert!(stats.compression_ratio() > 1.0, "{stats:?}");
    } else {
        // Simulate `kill -9`: the process dies without writing the summary.
        std::mem::forget(w);
    }
    sent
}

fn lossless(s: &Session) -> Vec<(String, Vec<u8>)> {
    s.messages
        .iter()
        .filter(|m| m.is_lossless())
        .map(|m| (m.topic.clone(), m.data.clone()))
        .collect()
}

#[test]
fn session_roundtrips_with_metadata_and_foxglove_images() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let sent = write_session(&path, 20, true, 1 << 16);
    let s = Session::open_intact(&path).unwrap();
    assert!(s.finished);
    assert_eq!(lossless(&s), sent);
    // Decoding gives back the very messages.
    let first = s.topic("frames").next().unwrap();
    let (array, meta) = first.decode().unwrap();
    assert_eq!(
        CameraFrame::from_arrow(&array, &meta).unwrap(),
        frame(0, "corner")
    );
    // Episode and camera metadata.
    assert_eq!(s.info.episodes.len(), 1);
    assert_eq!(s.info.episodes[0].success, Some(true));
    assert_eq!(s.info.episodes[0].steps, Some(20));
    assert_eq!(s.info.success_rate(), Some(1.0));
    let (w, h, k) = s.info.cameras["corner"];
    assert_eq!((w, h), (32, 24));
    assert!((k.fx_px - frame(0, "corner").intrinsics.fx_px).abs() < 1e-9);
    // Foxglove RawImage channels hold the same pixels.
    let rgb = s.topic("/corner/rgb").next().unwrap();
    assert_eq!(rgb.encoding, "protobuf");
    let img = RawImage::decode(rgb.data.as_slice()).unwrap();
    assert_eq!(
        (img.width, img.height, img.encoding.as_str(), img.step),
        (32, 24, "rgb8", 96)
    );
    assert_eq!(&img.data[..], &frame(0, "corner").rgb[..]);
    let depth =
        RawImage::decode(s.topic("/gripperPOV/depth").next().unwrap().data.as_slice()).unwrap();
    assert_eq!(depth.encoding, "32FC1");
    let d0 = f32::from_le_bytes(depth.data[4..8].try_into().unwrap());
    assert_eq!(d0, frame(0, "gripperPOV").depth_m.unwrap()[1]);
}

#[test]
fn re_recording_a_replay_reproduces_the_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.mcap");
    write_session(&a, 8, true, 1 << 16);
    let original = Session::open_intact(&a).unwrap();
    // What the replay camera does: decode, hand the array on; the recorder encodes again.
    let b = dir.path().join("b.mcap");
    let mut w = SessionWriter::create(&b, WriterOptions::default()).unwrap();
    for m in original.messages.iter().filter(|m| m.is_lossless()) {
        let (array, meta) = m.decode().unwrap();
        w.write(&m.topic, &array, &meta, m.log_time_ns).unwrap();
    }
    w.finish().unwrap();
    let again = Session::open_intact(&b).unwrap();
    assert_eq!(lossless(&again), lossless(&original));
    assert_eq!(again.info, original.info);
}

#[test]
fn a_killed_writer_leaves_every_complete_chunk_readable() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let sent = write_session(&path, 30, false, 1 << 14);
    let s = Session::open(&path).unwrap();
    let got = lossless(&s);
    assert!(!s.finished);
    assert!(s.damage.is_some());
    assert!(
        got.len() > sent.len() / 2,
        "only {} of {} messages survived",
        got.len(),
        sent.len()
    );
    assert_eq!(
        &sent[..got.len()],
        &got[..],
        "survivors are not a prefix of what was sent"
    );
    // The episode start was written outside chunks, at once.
    assert_eq!(s.info.episodes.len(), 1);
    let err = s.require_intact().unwrap_err().to_string();
    assert!(
        err.contains("killed.mcap") && err.contains("readable"),
        "{err}"
    );
}

#[test]
fn truncation_anywhere_gives_a_prefix_and_names_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let sent = write_session(&path, 12, true, 1 << 14);
    let bytes = std::fs::read(&path).unwrap();
    let mut previous = 0;
    for cut in (8..bytes.len()).step_by(bytes.len() / 97) {
        let s = Session::from_bytes("cut.mcap".into(), &bytes[..cut]).unwrap();
        let got = lossless(&s);
        assert_eq!(&sent[..got.len()], &got[..], "cut at {cut}");
        assert!(got.len() >= previous, "a longer file gave fewer messages");
        previous = got.len();
        let d = s.damage.expect("a truncated file must report damage");
        assert!(d.offset <= cut as u64);
    }
}

#[test]
fn corruption_inside_a_chunk_keeps_the_chunks_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.mcap");
    let sent = write_session(&path, 12, true, 1 << 14);
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let s = Session::from_bytes("c.mcap".into(), &bytes).unwrap();
    let got = lossless(&s);
    assert!(s.damage.is_some());
    assert!(!got.is_empty() && got.len() < sent.len());
    assert_eq!(&sent[..got.len()], &got[..]);
}

#[test]
fn a_file_that_is_not_mcap_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, b"hello, this is not a session").unwrap();
    let err = Session::open(&path).unwrap_err().to_string();
    assert!(
        err.contains("notes.txt") && err.contains("not an MCAP file"),
        "{err}"
    );
    let missing = Session::open(dir.path().join("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("missing.mcap"), "{missing}");
}

#[test]
fn metadata_floats_survive_the_payload_exactly() {
    // serde_json's default float parser is not exact; the lossless payload must be.
    let mut meta = Meta::new();
    let awkward = [
        -0.19245008972987526f64,
        0.1 + 0.2,
        1e-300,
        154.50966799187808,
        -0.9622504486493761,
    ];
    meta.insert("values".into(), MetaValue::ListFloat(awkward.to_vec()));
    let array: arrow::array::ArrayRef =
        std::sync::Arc::new(arrow::array::Float32Array::from(vec![1.0f32]));
    let bytes = payload::encode(&array, &meta).unwrap();
    let (_, back) = payload::decode(&bytes).unwrap();
    assert_eq!(back, meta);
    assert_eq!(payload::encode(&array, &back).unwrap(), bytes);
}
