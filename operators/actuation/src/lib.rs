//! The actuator's safety logic, free of dora and of any robot driver, and what
//! the policy executes of its action chunks ([`ChunkExecutor`]).
//!
//! Every executed action is row 0 of the newest [`ActionChunk`], clamped to
//! per-dimension [`Limits`]. When no fresh chunk has arrived within the deadline
//! the actuator *holds*: zero arm motion (actions are deltas) and the last gripper
//! command. Malformed or out-of-order input never reaches the robot: it is counted
//! and the actuator keeps holding.

mod ensemble;

pub use ensemble::{ChunkExecutor, Execution};

use foresight_msgs::{ActionChunk, Header};

/// Per-dimension bounds of an action (arm dims, then gripper).
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Lower bounds.
    pub min: Vec<f32>,
    /// Upper bounds.
    pub max: Vec<f32>,
}

/// Bad actuator settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LimitsError {
    /// `min` and `max` differ in length.
    #[error(
        "limits: {min} lower bounds but {max} upper bounds; give one pair per action dimension"
    )]
    Mismatch {
        /// Number of lower bounds.
        min: usize,
        /// Number of upper bounds.
        max: usize,
    },
    /// A bound pair is inverted or not finite.
    #[error("limits: dimension {dim} has min {lo} > max {hi} (or a NaN)")]
    Inverted {
        /// Dimension index.
        dim: usize,
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
}

impl Limits {
    /// Checked limits.
    pub fn new(min: Vec<f32>, max: Vec<f32>) -> Result<Self, LimitsError> {
        if min.len() != max.len() {
            return Err(LimitsError::Mismatch {
                min: min.len(),
                max: max.len(),
            });
        }
        for (dim, (lo, hi)) in min.iter().zip(&max).enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(LimitsError::Inverted {
                    dim,
                    lo: *lo,
                    hi: *hi,
                });
            }
        }
        Ok(Self { min, max })
    }

    /// Symmetric limits [-bound, bound] on `dims` dimensions (Meta-World: 4 dims, 1.0).
    pub fn symmetric(dims: usize, bound: f32) -> Self {
        Self {
            min: vec![-bound; dims],
            max: vec![bound; dims],
        }
    }
}

/// What the robot is told to do this step.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Execute this (clamped) action.
    Execute {
        /// The action, arm dims then gripper.
        action: Vec<f32>,
        /// Which observation it answers.
        header: Header,
        /// How many values were clamped.
        clamped: usize,
    },
    /// Hold still: zero arm deltas, gripper as last commanded.
    Hold {
        /// The hold action.
        action: Vec<f32>,
        /// Why.
        reason: HoldReason,
    },
}

impl Command {
    /// The action values to send.
    pub fn action(&self) -> &[f32] {
        match self {
            Self::Execute { action, .. } | Self::Hold { action, .. } => action,
        }
    }
}

/// Why the actuator holds.
#[derive(Debug, Clone, PartialEq)]
pub enum HoldReason {
    /// No fresh action within the deadline.
    Stale {
        /// Age of the newest action, ns.
        age_ns: Option<u64>,
    },
    /// The chunk does not fit the limits' dimensions.
    WrongWidth {
        /// Values per action received.
        got: usize,
        /// Values per action expected.
        expected: usize,
    },
    /// The action holds a NaN or an infinite value (clamping cannot fix a NaN).
    NonFinite {
        /// The first dimension at fault.
        dim: usize,
    },
    /// A message on the action input could not be decoded.
    Undecodable {
        /// The decoder's error, naming the field.
        error: String,
    },
}

/// Clamp-and-hold state machine; time is passed in (monotonic ns) so it is testable.
#[derive(Debug, Clone)]
pub struct Actuator {
    limits: Limits,
    deadline_ns: u64,
    last_action_ns: Option<u64>,
    last_header: Option<Header>,
    gripper: f32,
    holding: bool,
}

impl Actuator {
    /// An actuator that holds after `deadline_ns` without a fresh action; the
    /// gripper holds at `initial_gripper` until the first command.
    pub fn new(limits: Limits, deadline_ns: u64, initial_gripper: f32) -> Self {
        Self {
            limits,
            deadline_ns,
            last_action_ns: None,
            last_header: None,
            gripper: initial_gripper,
            holding: false,
        }
    }

    fn dims(&self) -> usize {
        self.limits.min.len()
    }

    fn hold(&mut self, reason: HoldReason) -> Command {
        self.holding = true;
        let mut action = vec![0.0; self.dims()];
        if let Some(g) = action.last_mut() {
            *g = self.gripper;
        }
        Command::Hold { action, reason }
    }

    /// A new chunk arrived at `now_ns`. Returns `None` for a chunk older than the
    /// last executed one (out of order: ignored).
    pub fn on_chunk(&mut self, chunk: &ActionChunk, now_ns: u64) -> Option<Command> {
        if chunk.width() != self.dims() {
            return Some(self.hold(HoldReason::WrongWidth {
                got: chunk.width(),
                expected: self.dims(),
            }));
        }
        if let Some(last) = self.last_header {
            let h = chunk.header;
            if (h.episode, h.step) < (last.episode, last.step) {
                return None;
            }
        }
        let row = chunk.action(0)?;
        if let Some(dim) = row.iter().position(|v| !v.is_finite()) {
            return Some(self.hold(HoldReason::NonFinite { dim }));
        }
        let mut clamped = 0;
        let action: Vec<f32> = row
            .iter()
            .zip(self.limits.min.iter().zip(&self.limits.max))
            .map(|(v, (lo, hi))| {
                let c = v.clamp(*lo, *hi);
                clamped += usize::from(c != *v);
                c
            })
            .collect();
        if let Some(g) = action.last() {
            self.gripper = *g;
        }
        self.last_action_ns = Some(now_ns);
        self.last_header = Some(chunk.header);
        self.holding = false;
        Some(Command::Execute {
            action,
            header: chunk.header,
            clamped,
        })
    }

    /// A message on the action input that could not be decoded: hold (the last
    /// command may have been a motion, and nothing replaces it).
    pub fn on_undecodable(&mut self, error: String) -> Command {
        self.hold(HoldReason::Undecodable { error })
    }

    /// A control tick at `now_ns`: `Some(Hold)` when the newest action has just
    /// become older than the deadline. The hold is sent once per stale period
    /// (actions are deltas: one zero command stops the arm); before the first
    /// action nothing has moved and nothing is sent.
    pub fn on_tick(&mut self, now_ns: u64) -> Option<Command> {
        let age_ns = now_ns.saturating_sub(self.last_action_ns?);
        if age_ns <= self.deadline_ns || self.holding {
            return None;
        }
        Some(self.hold(HoldReason::Stale {
            age_ns: Some(age_ns),
        }))
    }

    /// Whether the last command was a hold.
    pub fn is_holding(&self) -> bool {
        self.holding
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(step: i64, rows: &[[f32; 4]]) -> ActionChunk {
        ActionChunk {
            header: Header {
                stamp_ns: 0,
                episode: 0,
                step,
            },
            arm_dims: 3,
            values: rows.iter().flatten().copied().collect(),
        }
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn actions_are_clamped_to_the_limits() {
        let mut a = Actuator::new(
            Limits::new(vec![-1.0, -0.5, -1.0, -1.0], vec![1.0, 0.5, 1.0, 1.0]).unwrap(),
            100 * MS,
            -1.0,
        );
        let cmd = a
            .on_chunk(&chunk(0, &[[2.0, -0.7, 0.3, 5.0], [9.0, 9.0, 9.0, 9.0]]), 0)
            .unwrap();
        assert_eq!(
            cmd,
            Command::Execute {
                action: vec![1.0, -0.5, 0.3, 1.0],
                header: chunk(0, &[]).header,
                clamped: 3
            }
        );
    }

    #[test]
    fn stale_input_holds_once_with_the_last_gripper() {
        let mut a = Actuator::new(Limits::symmetric(4, 1.0), 100 * MS, -1.0);
        // Nothing received yet: nothing has moved, nothing to hold.
        assert_eq!(a.on_tick(0), None);
        a.on_chunk(&chunk(0, &[[0.5, 0.5, 0.5, 0.8]]), 10 * MS);
        assert_eq!(a.on_tick(60 * MS), None);
        assert_eq!(
            a.on_tick(110 * MS),
            None,
            "exactly at the deadline is still fresh"
        );
        let hold = a.on_tick(111 * MS).unwrap();
        assert_eq!(hold.action(), &[0.0, 0.0, 0.0, 0.8]);
        assert!(
            matches!(hold, Command::Hold { reason: HoldReason::Stale { age_ns: Some(a) }, .. } if a == 101 * MS)
        );
        assert!(a.is_holding());
        assert_eq!(
            a.on_tick(200 * MS),
            None,
            "the hold is sent once per stale period"
        );
        // A fresh chunk resumes execution; staleness is measured from it again.
        assert!(matches!(
            a.on_chunk(&chunk(1, &[[0.1, 0.0, 0.0, 0.8]]), 220 * MS),
            Some(Command::Execute { .. })
        ));
        assert!(!a.is_holding());
        assert_eq!(a.on_tick(300 * MS), None);
        assert!(a.on_tick(321 * MS).is_some());
    }

    #[test]
    fn out_of_order_and_wrong_width_chunks_never_execute() {
        let mut a = Actuator::new(Limits::symmetric(4, 1.0), 100 * MS, 0.0);
        a.on_chunk(&chunk(5, &[[0.1, 0.1, 0.1, 0.5]]), 0);
        assert_eq!(a.on_chunk(&chunk(4, &[[1.0, 1.0, 1.0, 1.0]]), 1), None);
        let wide = ActionChunk {
            header: Header::default(),
            arm_dims: 6,
            values: vec![1.0; 7],
        };
        let cmd = a.on_chunk(&wide, 2).unwrap();
        assert!(matches!(
            cmd,
            Command::Hold {
                reason: HoldReason::WrongWidth {
                    got: 7,
                    expected: 4
                },
                ..
            }
        ));
        assert_eq!(cmd.action(), &[0.0, 0.0, 0.0, 0.5]);
    }

    #[test]
    fn nan_infinite_and_undecodable_actions_hold_and_never_reach_the_robot() {
        let mut a = Actuator::new(Limits::symmetric(4, 1.0), 100 * MS, 0.0);
        a.on_chunk(&chunk(0, &[[0.5, 0.5, 0.5, 0.7]]), 0);
        for (i, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]
            .into_iter()
            .enumerate()
        {
            let mut row = [0.1, 0.1, 0.1, 0.1];
            row[i % 4] = bad;
            let cmd = a.on_chunk(&chunk(1 + i as i64, &[row]), 1).unwrap();
            assert!(
                matches!(cmd, Command::Hold { reason: HoldReason::NonFinite { dim }, .. } if dim == i % 4),
                "{cmd:?}"
            );
            // The hold keeps the last good gripper, and every value is finite.
            assert_eq!(cmd.action(), &[0.0, 0.0, 0.0, 0.7]);
        }
        let cmd = a.on_undecodable("ActionChunk: `steps` is missing".into());
        assert!(matches!(
            cmd,
            Command::Hold {
                reason: HoldReason::Undecodable { .. },
                ..
            }
        ));
        assert!(cmd.action().iter().all(|v| v.is_finite()));
        assert!(a.is_holding());
    }

    #[test]
    fn bad_limits_are_rejected() {
        assert_eq!(
            Limits::new(vec![0.0], vec![1.0, 2.0]),
            Err(LimitsError::Mismatch { min: 1, max: 2 })
        );
        assert!(matches!(
            Limits::new(vec![1.0], vec![0.0]),
            Err(LimitsError::Inverted { dim: 0, .. })
        ));
    }
}
