//! `foresight compare`: lossless payloads of two sessions, topic by topic.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use foresight_recording::Session;

/// Lossless payloads per topic, in order.
fn payloads(s: &Session) -> BTreeMap<&str, Vec<&[u8]>> {
    let mut map: BTreeMap<&str, Vec<&[u8]>> = BTreeMap::new();
    for m in s.messages.iter().filter(|m| m.is_lossless()) {
        map.entry(&m.topic).or_default().push(&m.data);
    }
    map
}

pub fn run(a: &Path, b: &Path, topics: &[String]) -> eyre::Result<ExitCode> {
    let (sa, sb) = (Session::open_intact(a)?, Session::open_intact(b)?);
    let (pa, pb) = (payloads(&sa), payloads(&sb));
    let wanted: Vec<&str> = if topics.is_empty() { pa.keys().copied().collect() } else { topics.iter().map(String::as_str).collect() };
    let mut same = true;
    for topic in wanted {
        let (x, y) = (pa.get(topic).map_or(&[][..], Vec::as_slice), pb.get(topic).map_or(&[][..], Vec::as_slice));
        let first_diff = x.iter().zip(y).position(|(p, q)| p != q);
        let verdict = match (first_diff, x.len() == y.len()) {
            (None, true) => "identical".to_string(),
            (None, false) => format!("{} vs {} messages", x.len(), y.len()),
            (Some(i), _) => format!("message {i} differs"),
        };
        same &= verdict == "identical";
        println!("{topic:<24} {:>6} {:>6}  {verdict}", x.len(), y.len());
    }
    Ok(if same { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
