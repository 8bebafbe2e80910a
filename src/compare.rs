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
    let wanted: Vec<&str> = if topics.is_empty() {
        pa.keys().copied().collect()
    } else {
        topics.iter().map(String::as_str).collect()
    };
    let mut same = true;
    for topic in wanted {
        let (x, y) = (
            pa.get(topic).map_or(&[][..], Vec::as_slice),
            pb.get(topic).map_or(&[][..], Vec::as_slice),
        );
        let first_diff = x.iter().zip(y).position(|(p, q)| p != q);
        let verdict = match (first_diff, x.len() == y.len()) {
            (None, true) => "identical".to_string(),
            (None, false) => format!("{} vs {} messages", x.len(), y.len()),
            (Some(i), _) => format!("message {i} differs"),
        };
        same &= verdict == "identical";
        println!("{topic:<24} {:>6} {:>6}  {verdict}", x.len(), y.len());
        if let Some(i) = first_diff {
            explain(x[i], y[i]);
        }
    }
    Ok(if same {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Say what differs between two lossless payloads: metadata keys or the Arrow data.
fn explain(a: &[u8], b: &[u8]) {
    use foresight_recording::payload::decode;
    let (Ok((xa, ma)), Ok((xb, mb))) = (decode(a), decode(b)) else {
        println!("    (one of the payloads does not decode)");
        return;
    };
    for key in ma.keys().chain(mb.keys().filter(|k| !ma.contains_key(*k))) {
        if ma.get(key) != mb.get(key) {
            println!(
                "    metadata `{key}`: {:?} vs {:?}",
                ma.get(key),
                mb.get(key)
            );
        }
    }
    if xa.data_type() != xb.data_type() {
        println!(
            "    data type: {:?} vs {:?}",
            xa.data_type(),
            xb.data_type()
        );
    } else if xa.to_data() != xb.to_data() {
        println!("    same type, different values");
    } else {
        println!(
            "    same metadata and values, different encoding ({} vs {} bytes)",
            a.len(),
            b.len()
        );
    }
}
