//! `foresight bench graph`: collection and replay rates of the real graphs, side by side.
//!
//! For each resolution it collects expert episodes with `dataflows/collect.yml`
//! (the simulator's rate is the reference: the loop runs at most this fast), then
//! replays that session through `dataflow.yml` at full speed and reads the nodes'
//! timing reports: steps per second, the ratio to the simulator, per-hop latency
//! (p50, p99), busy time per step of each node (the largest is the bottleneck), and
//! the recorder's write rate and compression.

use std::collections::BTreeMap;
use std::time::Duration;

use foresight::dataflow::{
    point_policy, replace_arg, require_binaries, rewrite, run, set_env, without_node,
};
use foresight_recording::Session;

/// One `timing <node> <label> n= p50_ms= p99_ms= mean_ms=` line.
#[derive(Debug, Clone, Copy, Default)]
struct Timing {
    n: f64,
    p50_ms: f64,
    p99_ms: f64,
    mean_ms: f64,
}

fn timings(log: &str) -> BTreeMap<(String, String), Timing> {
    let mut out = BTreeMap::new();
    for line in log.lines() {
        let Some(rest) = line.split("timing ").nth(1) else {
            continue;
        };
        let mut parts = rest.split_whitespace();
        let (Some(node), Some(label)) = (parts.next(), parts.next()) else {
            continue;
        };
        let mut t = Timing::default();
        for kv in parts {
            let Some((k, v)) = kv.split_once('=') else {
                continue;
            };
            let v: f64 = v.parse().unwrap_or(0.0);
            match k {
                "n" => t.n = v,
                "p50_ms" => t.p50_ms = v,
                "p99_ms" => t.p99_ms = v,
                "mean_ms" => t.mean_ms = v,
                _ => {}
            }
        }
        out.insert((node.to_string(), label.to_string()), t);
    }
    out
}

/// The number after `key` in the first line containing `marker`.
fn number_after(log: &str, marker: &str, key: &str) -> Option<f64> {
    let line = log.lines().find(|l| l.contains(marker))?;
    let after = line.split(key).nth(1)?;
    let num: String = after
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    num.parse().ok()
}

/// The camera's `... (R frames/s)` at the end of its replay line.
fn frames_per_s(log: &str) -> Option<f64> {
    let line = log.lines().find(|l| l.contains("camera: replayed"))?;
    let head = line.split(" frames/s)").next()?;
    head.rsplit('(').next()?.trim().parse().ok()
}

pub fn graph(resolutions: &[u32], episodes: usize) -> eyre::Result<()> {
    require_binaries(&[
        "camera",
        "depth-annotator",
        "tracker",
        "recorder",
        "actuator",
        "policy",
    ])?;
    println!(
        "foresight bench graph: {episodes} pick-place-v3 episodes per resolution, two cameras"
    );
    for &res in resolutions {
        let dir = tempfile::tempdir()?;
        let session = dir.path().join(format!("collect-{res}.mcap"));
        let doc = rewrite("dataflows/collect.yml", |id, node| match id {
            "sim" => {
                set_env(node, "EPISODES", &episodes.to_string());
                set_env(node, "WIDTH", &res.to_string());
                set_env(node, "HEIGHT", &res.to_string());
            }
            "recorder" => replace_arg(
                node,
                "../recordings/pick-place-v3.mcap",
                &session.to_string_lossy(),
            ),
            _ => {}
        })?;
        let log = run(&doc, dir.path(), Duration::from_secs(600))?;
        let collected = Session::open_intact(&session)?;
        let steps: i64 = collected.info.episodes.iter().filter_map(|e| e.steps).sum();
        let sim_s = number_after(&log, "successful episodes of", ", ").unwrap_or(f64::NAN);
        let sim_rate = steps as f64 / sim_s;

        let out = dir.path().join(format!("replay-{res}.mcap"));
        let rrd = dir.path().join(format!("replay-{res}.rrd"));
        let doc = rewrite("dataflow.yml", |id, node| match id {
            "camera" => replace_arg(
                node,
                "recordings/pick-place-v3.mcap",
                &session.to_string_lossy(),
            ),
            "recorder" => replace_arg(node, "out/annotated.mcap", &out.to_string_lossy()),
            "viewer" => replace_arg(node, "out/session.rrd", &rrd.to_string_lossy()),
            "policy" => point_policy(node, &dir.path().join(format!("policy-{res}.json"))),
            _ => {}
        })?;
        // The data plane alone first (the policy node removed), then the whole graph.
        let mut plane = doc.clone();
        without_node(&mut plane, "policy");
        let log = run(&plane, dir.path(), Duration::from_secs(600))?;
        let replay_rate = frames_per_s(&log).unwrap_or(f64::NAN) / 2.0;
        let t = timings(&log);
        let with_policy = run(&doc, dir.path(), Duration::from_secs(600))?;
        let policy_rate = frames_per_s(&with_policy).unwrap_or(f64::NAN) / 2.0;
        let tp = timings(&with_policy);
        println!("\n{res}x{res} px: {steps} steps");
        println!("  collection (sim + expert + actuator + recorder): {sim_rate:.1} steps/s");
        println!(
            "  replay of the data plane at full speed:          {replay_rate:.1} steps/s = {:.2}x the collection rate",
            replay_rate / sim_rate
        );
        let policy_busy = tp
            .get(&("policy".to_string(), "busy".to_string()))
            .map_or(f64::NAN, |v| v.n * v.mean_ms / steps as f64);
        println!(
            "  replay with the policy node (dataflow.yml as is): {policy_rate:.1} steps/s; policy busy {policy_busy:.1} ms per step ({:.0} steps/s at most)",
            1e3 / policy_busy
        );
        println!("  the data plane without the policy:");
        println!("  per-hop latency, ms (p50 / p99):");
        for ((node, label), v) in &t {
            if let Some(input) = label.strip_prefix("hop:") {
                println!(
                    "    {input:>14} -> {node:<16} {:>8.3} / {:>8.3}",
                    v.p50_ms, v.p99_ms
                );
            }
        }
        println!("  busy time per step, ms:");
        let mut worst = (String::new(), 0.0);
        for ((node, label), v) in &t {
            if label == "busy" {
                let per_step = v.n * v.mean_ms / steps as f64;
                println!("    {node:<16} {per_step:>8.3}");
                if per_step > worst.1 {
                    worst = (node.clone(), per_step);
                }
            }
        }
        println!(
            "  bottleneck: {} ({:.3} ms per step, {:.0} steps/s at most)",
            worst.0,
            worst.1,
            1e3 / worst.1
        );
        let raw_mb = number_after(&log, "recorder: wrote", "messages (").unwrap_or(f64::NAN);
        let ratio = number_after(&log, "recorder: wrote", "compression ").unwrap_or(f64::NAN);
        if let Some(busy) = t.get(&("recorder".to_string(), "busy".to_string())) {
            let busy_s = busy.n * busy.mean_ms / 1e3;
            println!(
                "  recorder: {:.1} MB/s of its write time, compression {ratio:.2}x ({raw_mb:.1} MB raw)",
                raw_mb / busy_s
            );
        }
    }
    println!(
        "\nmachine: {} cores; rerun with `foresight bench graph` (README, Benchmarks)",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_are_parsed() {
        let log = "11:00 stdout camera: camera: replayed 1058 messages (354 frames) from x.mcap in 0.60 s (591.7 frames/s)\n\
                   11:00 stdout recorder: timing recorder hop:frames n=354 p50_ms=0.512 p99_ms=2.000 mean_ms=0.700\n\
                   11:00 stdout recorder: recorder: wrote 2115 messages (82.3 MB raw, 19.4 MB on disk, compression 4.25x, 1 MB/s)";
        assert_eq!(frames_per_s(log), Some(591.7));
        let t = timings(log);
        let hop = t[&("recorder".to_string(), "hop:frames".to_string())];
        assert_eq!((hop.n, hop.p50_ms, hop.p99_ms), (354.0, 0.512, 2.0));
        assert_eq!(
            number_after(log, "recorder: wrote", "messages ("),
            Some(82.3)
        );
        assert_eq!(
            number_after(log, "recorder: wrote", "compression "),
            Some(4.25)
        );
    }
}
