//! `foresight inspect`: what a session holds.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use foresight_recording::Session;

pub fn run(path: &Path) -> eyre::Result<ExitCode> {
    let s = Session::open(path)?;
    let mut topics: BTreeMap<&str, (usize, usize, &str)> = BTreeMap::new();
    for m in &s.messages {
        let e = topics.entry(&m.topic).or_insert((0, 0, &m.encoding));
        e.0 += 1;
        e.1 += m.data.len();
    }
    println!(
        "{}: {} messages{}",
        path.display(),
        s.messages.len(),
        if s.finished { "" } else { " (unfinished)" }
    );
    println!(
        "{:<28} {:>8} {:>12}  encoding",
        "topic", "messages", "bytes"
    );
    for (topic, (n, bytes, enc)) in &topics {
        println!("{topic:<28} {n:>8} {bytes:>12}  {enc}");
    }
    for (name, (w, h, k)) in &s.info.cameras {
        println!(
            "camera {name}: {w}x{h} px, fx {:.2} fy {:.2} cx {:.2} cy {:.2} px",
            k.fx_px, k.fy_px, k.cx_px, k.cy_px
        );
    }
    for e in &s.info.episodes {
        let outcome = match e.success {
            Some(true) => "success",
            Some(false) => "failure",
            None => "not ended",
        };
        let steps = e.steps.map(|n| format!("{n} steps")).unwrap_or_default();
        let seed = e.seed.map(|s| format!(" (seed {s})")).unwrap_or_default();
        println!(
            "episode {}: {} \"{}\" {outcome} {steps}{seed}",
            e.episode, e.task, e.instruction
        );
    }
    if let Some(rate) = s.info.success_rate() {
        println!("success rate: {:.1} %", rate * 100.0);
    }
    match &s.damage {
        Some(d) if s.finished || d.offset > 0 => {
            println!("damaged at byte {}: {}", d.offset, d.reason);
            Ok(ExitCode::from(2))
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// One line per lossless message of `topic`: log time, stamp, episode, step, size.
pub fn dump(path: &Path, topic: &str) -> eyre::Result<ExitCode> {
    let s = Session::open(path)?;
    let mut n = 0;
    for m in s.topic(topic) {
        n += 1;
        let (episode, step) = match m.decode() {
            Ok((_, meta)) => {
                let int = |k: &str| match meta.get(k) {
                    Some(foresight_msgs::MetaValue::Int(v)) => v.to_string(),
                    _ => "-".into(),
                };
                (int("episode"), int("step"))
            }
            Err(_) => ("-".into(), "-".into()),
        };
        println!(
            "{:>20} {:>16} episode {episode:>3} step {step:>4} {:>8} bytes",
            m.log_time_ns,
            m.publish_time_ns,
            m.data.len()
        );
    }
    if n == 0 {
        eyre::bail!(
            "{}: no messages on `{topic}`; `foresight inspect` lists the topics",
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
