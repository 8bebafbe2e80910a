//! Per-message timing a node reports at exit: how long messages took to arrive
//! (one hop, from the sender's dora timestamp) and how long the node was busy.
//!
//! The lines have a fixed shape so `foresight bench graph` can read them:
//! `timing <node> <what> n=<count> p50_ms=<x> p99_ms=<y> mean_ms=<z>`.

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime};

use dora_node_api::Metadata;

/// Collected durations per label.
#[derive(Debug, Default)]
pub struct Timings {
    samples: BTreeMap<String, Vec<f64>>,
}

impl Timings {
    /// Record `d` under `label`.
    pub fn add(&mut self, label: &str, d: Duration) {
        self.samples
            .entry(label.to_string())
            .or_default()
            .push(d.as_secs_f64() * 1e3);
    }

    /// Record the hop latency of a received message: now minus its send time.
    pub fn hop(&mut self, input: &str, metadata: &Metadata) {
        let sent = metadata.timestamp().get_time().to_system_time();
        if let Ok(d) = SystemTime::now().duration_since(sent) {
            self.add(&format!("hop:{input}"), d);
        }
    }

    /// Time `f` under `label`.
    pub fn busy<T>(&mut self, label: &str, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let out = f();
        self.add(label, t.elapsed());
        out
    }

    /// The report lines (empty labels are skipped).
    pub fn report(&self, node: &str) -> Vec<String> {
        self.samples
            .iter()
            .filter(|(_, v)| !v.is_empty())
            .map(|(label, v)| {
                let mut s = v.clone();
                s.sort_by(f64::total_cmp);
                let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
                let mean = s.iter().sum::<f64>() / s.len() as f64;
                format!(
                    "timing {node} {label} n={} p50_ms={:.3} p99_ms={:.3} mean_ms={:.3}",
                    s.len(),
                    q(0.5),
                    q(0.99),
                    mean
                )
            })
            .collect()
    }

    /// Print the report to stdout.
    pub fn print(&self, node: &str) {
        for line in self.report(node) {
            println!("{line}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_read_from_sorted_samples() {
        let mut t = Timings::default();
        for ms in [5u64, 1, 3, 2, 4] {
            t.add("busy", Duration::from_millis(ms));
        }
        assert_eq!(
            t.report("x"),
            vec!["timing x busy n=5 p50_ms=3.000 p99_ms=5.000 mean_ms=3.000".to_string()]
        );
    }
}
