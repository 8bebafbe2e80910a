//! What to execute of a stream of action chunks: the first action of the newest
//! chunk (receding horizon), or ACT's temporal ensemble of every chunk that
//! covers the current step.
//!
//! ACT (Zhao et al., 2023) averages, for step t, the actions that the chunks
//! predicted at steps t − K + 1 … t give for t, weighted by exp(−m · i) with
//! i = 0 for the oldest prediction: older predictions weigh more, and a larger m
//! trusts new observations faster. ACT uses m = 0.01.

use std::collections::VecDeque;

use foresight_msgs::ActionChunk;

/// How the action of a step is chosen from the chunks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Execution {
    /// Row 0 of the newest chunk (the paper's execution).
    Receding,
    /// ACT's temporal ensemble with weight exp(−m · i).
    Ensemble {
        /// The decay m.
        m: f32,
    },
}

/// The chunks that may still cover a coming step, and the rule that mixes them.
#[derive(Debug, Clone)]
pub struct ChunkExecutor {
    execution: Execution,
    /// (episode, step it was predicted at, chunk), oldest first.
    chunks: VecDeque<(i64, i64, ActionChunk)>,
}

impl ChunkExecutor {
    /// An executor with no chunk yet.
    pub fn new(execution: Execution) -> Self {
        Self {
            execution,
            chunks: VecDeque::new(),
        }
    }

    /// The action to execute at the chunk's step: its header, one row of
    /// `arm_dims + 1` values. A new episode or a step that goes backwards forgets
    /// the older chunks.
    pub fn next(&mut self, chunk: &ActionChunk) -> ActionChunk {
        let (episode, step) = (chunk.header.episode, chunk.header.step);
        let width = chunk.width();
        if self
            .chunks
            .back()
            .is_some_and(|(e, s, c)| *e != episode || *s >= step || c.width() != width)
        {
            self.chunks.clear();
        }
        self.chunks.push_back((episode, step, chunk.clone()));
        // Only chunks whose rows still reach this step matter.
        while self
            .chunks
            .front()
            .is_some_and(|(_, s, c)| (step - s) as usize >= c.steps())
        {
            self.chunks.pop_front();
        }
        let values = match self.execution {
            Execution::Receding => chunk.action(0).map(<[f32]>::to_vec).unwrap_or_default(),
            Execution::Ensemble { m } => {
                let mut sum = vec![0f32; width];
                let mut total = 0f32;
                for (i, (_, s, c)) in self.chunks.iter().enumerate() {
                    let Some(row) = c.action((step - s) as usize) else {
                        continue;
                    };
                    let w = (-m * i as f32).exp();
                    for (acc, v) in sum.iter_mut().zip(row) {
                        *acc += w * v;
                    }
                    total += w;
                }
                sum.iter().map(|v| v / total).collect()
            }
        };
        ActionChunk {
            header: chunk.header,
            arm_dims: chunk.arm_dims,
            values,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresight_msgs::Header;

    /// A K = 3 chunk predicted at `step` whose row r holds `base + r` everywhere.
    fn chunk(episode: i64, step: i64, base: f32) -> ActionChunk {
        ActionChunk {
            header: Header {
                stamp_ns: 0,
                episode,
                step,
            },
            arm_dims: 1,
            values: (0..3).flat_map(|r| [base + r as f32; 2]).collect(),
        }
    }

    #[test]
    fn receding_horizon_executes_the_newest_first_row() {
        let mut x = ChunkExecutor::new(Execution::Receding);
        assert_eq!(x.next(&chunk(0, 0, 10.0)).values, [10.0, 10.0]);
        assert_eq!(x.next(&chunk(0, 1, 20.0)).values, [20.0, 20.0]);
    }

    #[test]
    fn the_ensemble_weighs_every_covering_chunk_as_act_does() {
        let m = 0.5f32;
        let mut x = ChunkExecutor::new(Execution::Ensemble { m });
        assert_eq!(x.next(&chunk(0, 0, 10.0)).values, [10.0, 10.0]);
        // Step 1: the chunk of step 0 says 11 (its row 1), the new one 20.
        let a = x.next(&chunk(0, 1, 20.0)).values[0];
        let want = (11.0 + 20.0 * (-m).exp()) / (1.0 + (-m).exp());
        assert!((a - want).abs() < 1e-5, "{a} vs {want}");
        // Step 2: rows 2, 1, 0 of the chunks of steps 0, 1, 2.
        let a = x.next(&chunk(0, 2, 30.0)).values[0];
        let w = [1.0, (-m).exp(), (-2.0 * m).exp()];
        let want = (12.0 * w[0] + 21.0 * w[1] + 30.0 * w[2]) / w.iter().sum::<f32>();
        assert!((a - want).abs() < 1e-4, "{a} vs {want}");
        // Step 3: the chunk of step 0 no longer reaches it.
        let a = x.next(&chunk(0, 3, 40.0)).values[0];
        let want = (22.0 * w[0] + 31.0 * w[1] + 40.0 * w[2]) / w.iter().sum::<f32>();
        assert!((a - want).abs() < 1e-4, "{a} vs {want}");
    }

    #[test]
    fn a_new_episode_forgets_the_old_chunks() {
        let mut x = ChunkExecutor::new(Execution::Ensemble { m: 0.01 });
        x.next(&chunk(0, 0, 10.0));
        x.next(&chunk(0, 1, 10.0));
        assert_eq!(x.next(&chunk(1, 0, 50.0)).values, [50.0, 50.0]);
        // A step that does not advance (a repeated answer) starts over too.
        assert_eq!(x.next(&chunk(1, 0, 60.0)).values, [60.0, 60.0]);
    }
}
