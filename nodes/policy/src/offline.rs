//! The offline action error: the policy's action for a step against the action
//! recorded at that step (replays carry it), in raw action units, beside the
//! error a policy that always sends zeros would make.

use std::collections::BTreeMap;

use foresight_msgs::ActionChunk;
use serde::Serialize;

/// Running comparison.
#[derive(Debug, Default)]
pub struct OfflineError {
    ours: BTreeMap<(i64, i64), Vec<f32>>,
    recorded: BTreeMap<(i64, i64), Vec<f32>>,
    abs_sum: Vec<f64>,
    zero_sum: Vec<f64>,
    gripper_agree: usize,
    steps: usize,
}

/// The summary printed at the end (and written with `--report`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Steps compared.
    pub steps: usize,
    /// Mean absolute arm error per dimension.
    pub arm_mae: Vec<f64>,
    /// Its mean over the dimensions.
    pub arm_mae_mean: f64,
    /// The same for an all-zero action (the scale of the recorded actions).
    pub zero_action_mae_mean: f64,
    /// Share of steps whose gripper command (open/close) matches.
    pub gripper_agreement: f64,
}

fn key(a: &ActionChunk) -> (i64, i64) {
    (a.header.episode, a.header.step)
}

impl OfflineError {
    /// The policy's action.
    pub fn ours(&mut self, a: &ActionChunk) {
        self.ours.insert(key(a), a.values.clone());
        self.compare(key(a));
    }

    /// The recorded action.
    pub fn recorded(&mut self, a: &ActionChunk) {
        if let Some(row) = a.action(0) {
            self.recorded.insert(key(a), row.to_vec());
            self.compare(key(a));
        }
    }

    fn compare(&mut self, k: (i64, i64)) {
        let (Some(ours), Some(rec)) = (self.ours.get(&k), self.recorded.get(&k)) else {
            return;
        };
        if ours.len() == rec.len() && !ours.is_empty() {
            let arm = ours.len() - 1;
            self.abs_sum.resize(arm, 0.0);
            self.zero_sum.resize(arm, 0.0);
            for i in 0..arm {
                self.abs_sum[i] += (ours[i] - rec[i]).abs() as f64;
                self.zero_sum[i] += rec[i].abs() as f64;
            }
            if (ours[arm] > 0.0) == (rec[arm] > 0.0) {
                self.gripper_agree += 1;
            }
            self.steps += 1;
        }
        self.ours.remove(&k);
        self.recorded.remove(&k);
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let n = self.steps.max(1) as f64;
        let arm_mae: Vec<f64> = self.abs_sum.iter().map(|s| s / n).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let zero: Vec<f64> = self.zero_sum.iter().map(|s| s / n).collect();
        Summary {
            steps: self.steps,
            arm_mae_mean: mean(&arm_mae),
            arm_mae,
            zero_action_mae_mean: mean(&zero),
            gripper_agreement: self.gripper_agree as f64 / n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresight_msgs::Header;

    fn chunk(step: i64, values: Vec<f32>) -> ActionChunk {
        ActionChunk {
            header: Header {
                stamp_ns: 0,
                episode: 0,
                step,
            },
            arm_dims: 3,
            values,
        }
    }

    #[test]
    fn pairs_steps_in_any_order_and_averages() {
        let mut e = OfflineError::default();
        e.recorded(&chunk(1, vec![1.0, 0.0, 0.0, 1.0]));
        e.ours(&chunk(0, vec![0.5, 0.0, 0.0, 1.0]));
        e.ours(&chunk(1, vec![0.0, 0.0, 0.0, -1.0]));
        e.recorded(&chunk(0, vec![1.0, 0.0, 0.0, 1.0]));
        let s = e.summary();
        assert_eq!(s.steps, 2);
        assert!((s.arm_mae[0] - 0.75).abs() < 1e-9);
        assert!((s.zero_action_mae_mean - 1.0 / 3.0).abs() < 1e-9);
        assert!((s.gripper_agreement - 0.5).abs() < 1e-9);
    }
}
