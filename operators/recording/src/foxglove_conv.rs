//! Camera frames as Foxglove protobuf messages (RawImage, CameraCalibration).

use foresight_msgs::CameraFrame;
use foxglove::Encode;
use foxglove::messages::{CameraCalibration, RawImage, Timestamp};

fn timestamp(stamp_ns: i64) -> Timestamp {
    let ns = stamp_ns.max(0) as u64;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn encode<M: Encode>(m: &M) -> Vec<u8> {
    let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(1024));
    // Encoding into a growable Vec cannot run out of space.
    let _ = m.encode(&mut buf);
    buf
}

/// The schema (name, encoding, data) of a Foxglove message type.
pub(crate) fn schema_of<M: Encode>() -> (String, String, Vec<u8>) {
    match M::get_schema() {
        Some(s) => (s.name, s.encoding, s.data.into_owned()),
        None => (String::new(), String::new(), Vec::new()),
    }
}

/// `rgb8` image bytes (one copy of the frame: protobuf needs its own buffer).
pub(crate) fn rgb(frame: &CameraFrame) -> Vec<u8> {
    encode(&RawImage {
        timestamp: Some(timestamp(frame.header.stamp_ns)),
        frame_id: frame.camera.clone(),
        width: frame.width,
        height: frame.height,
        encoding: "rgb8".into(),
        step: frame.width * 3,
        data: frame.rgb.to_vec().into(),
    })
}

/// `32FC1` depth in metres, if the frame has depth.
pub(crate) fn depth(frame: &CameraFrame) -> Option<Vec<u8>> {
    let d = frame.depth_m.as_ref()?;
    let mut bytes = Vec::with_capacity(d.len() * 4);
    for v in d.iter() {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    Some(encode(&RawImage {
        timestamp: Some(timestamp(frame.header.stamp_ns)),
        frame_id: frame.camera.clone(),
        width: frame.width,
        height: frame.height,
        encoding: "32FC1".into(),
        step: frame.width * 4,
        data: bytes.into(),
    }))
}

/// Pinhole calibration (no distortion).
pub(crate) fn calibration(frame: &CameraFrame) -> Vec<u8> {
    let k = frame.intrinsics;
    encode(&CameraCalibration {
        timestamp: Some(timestamp(frame.header.stamp_ns)),
        frame_id: frame.camera.clone(),
        width: frame.width,
        height: frame.height,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![
            k.fx_px, 0.0, k.cx_px, 0.0, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    })
}
