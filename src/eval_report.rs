//! `eval.json` in LeRobot's `eval_info.json` shape, from the simulator's
//! per-episode results: `per_episode`, `per_task` (with 95 % Wilson intervals)
//! and `overall`.

use std::collections::BTreeMap;
use std::path::Path;

use eyre::{Result, WrapErr, eyre};
use serde::{Deserialize, Serialize};

/// One finished episode, as `sim-metaworld` appends it to its `RESULTS` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Task name.
    pub task: String,
    /// Episode index within the task's run.
    pub episode: i64,
    /// The seed that placed the objects.
    pub seed: i64,
    /// `info["success"]` at any step.
    pub success: bool,
    /// Steps taken (the episode ends at the first success).
    pub steps: i64,
    /// The first step with success, if any.
    pub first_success_step: Option<i64>,
    /// Wall time of the episode, seconds.
    pub wall_s: f64,
    /// Initial object position, metres.
    #[serde(default)]
    pub object_init_m: Vec<f64>,
    /// Goal position, metres.
    #[serde(default)]
    pub goal_m: Vec<f64>,
}

/// A success rate with its 95 % Wilson score interval, in percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Episodes.
    pub n: usize,
    /// Successful episodes.
    pub successes: usize,
    /// 100 · successes / n.
    pub pc_success: f64,
    /// Lower end of the 95 % Wilson interval, percent.
    pub ci_low: f64,
    /// Upper end of the 95 % Wilson interval, percent.
    pub ci_high: f64,
}

impl Rate {
    /// The rate of `successes` in `n` (n = 0 gives 0 in [0, 100]).
    pub fn new(successes: usize, n: usize) -> Self {
        let (lo, hi) = wilson(successes, n);
        Self {
            n,
            successes,
            pc_success: if n == 0 {
                0.0
            } else {
                100.0 * successes as f64 / n as f64
            },
            ci_low: 100.0 * lo,
            ci_high: 100.0 * hi,
        }
    }
}

/// The 95 % Wilson score interval of a binomial proportion (z = 1.96).
pub fn wilson(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// One task's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSummary {
    /// The rate and its interval.
    #[serde(flatten)]
    pub rate: Rate,
    /// Mean steps of the successful episodes (`None` without one).
    pub mean_steps_to_success: Option<f64>,
    /// Mean wall time per episode, seconds.
    pub mean_wall_s: f64,
    /// Closed-loop steps per second over the task's episodes.
    pub steps_per_s: f64,
}

/// The whole `eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalInfo {
    /// Every episode, in task order.
    pub per_episode: Vec<EpisodeResult>,
    /// Per task.
    pub per_task: BTreeMap<String, TaskSummary>,
    /// All episodes together, and the mean of the per-task rates.
    pub overall: Overall,
    /// How the numbers were made (checkpoint, seed stream, max steps, command).
    pub settings: serde_json::Value,
}

/// The figures over all tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Overall {
    /// Pooled over every episode.
    #[serde(flatten)]
    pub rate: Rate,
    /// Mean of the per-task success rates, percent.
    pub mean_task_pc_success: f64,
}

/// Summarise `episodes` (any order; kept grouped by task in the given task order).
pub fn summarise(
    tasks: &[String],
    episodes: &[EpisodeResult],
    settings: serde_json::Value,
) -> EvalInfo {
    let mut per_episode = Vec::new();
    let mut per_task = BTreeMap::new();
    for task in tasks {
        let mut rows: Vec<&EpisodeResult> = episodes.iter().filter(|e| &e.task == task).collect();
        rows.sort_by_key(|e| e.episode);
        let wins: Vec<&&EpisodeResult> = rows.iter().filter(|e| e.success).collect();
        let steps: i64 = rows.iter().map(|e| e.steps).sum();
        let wall: f64 = rows.iter().map(|e| e.wall_s).sum();
        per_task.insert(
            task.clone(),
            TaskSummary {
                rate: Rate::new(wins.len(), rows.len()),
                mean_steps_to_success: (!wins.is_empty())
                    .then(|| wins.iter().map(|e| e.steps as f64).sum::<f64>() / wins.len() as f64),
                mean_wall_s: wall / rows.len().max(1) as f64,
                steps_per_s: steps as f64 / wall.max(1e-9),
            },
        );
        per_episode.extend(rows.into_iter().cloned());
    }
    let wins = per_episode.iter().filter(|e| e.success).count();
    let mean_task =
        per_task.values().map(|t| t.rate.pc_success).sum::<f64>() / per_task.len().max(1) as f64;
    EvalInfo {
        overall: Overall {
            rate: Rate::new(wins, per_episode.len()),
            mean_task_pc_success: mean_task,
        },
        per_episode,
        per_task,
        settings,
    }
}

/// The episodes of a `RESULTS` file (JSON lines); a torn last line (a run that was
/// killed while writing) is dropped, any other bad line is an error naming it.
pub fn read_results(path: &Path) -> Result<Vec<EpisodeResult>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).wrap_err_with(|| format!("reading {}", path.display())),
    };
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str(line) {
            Ok(r) => out.push(r),
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => {}
            Err(e) => return Err(eyre!("{} line {}: {e}", path.display(), i + 1)),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(task: &str, i: i64, success: bool) -> EpisodeResult {
        EpisodeResult {
            task: task.into(),
            episode: i,
            seed: 2_000_000 + i,
            success,
            steps: if success { 50 } else { 200 },
            first_success_step: success.then_some(50),
            wall_s: 2.0,
            object_init_m: vec![0.0; 3],
            goal_m: vec![0.0; 3],
        }
    }

    #[test]
    fn wilson_matches_published_values() {
        // 8 of 10: [0.490, 0.943] (Wilson 1927; Newcombe 1998, table I).
        let (lo, hi) = wilson(8, 10);
        assert!(
            (lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3,
            "{lo} {hi}"
        );
        // 0 of 20 and 20 of 20 touch the ends, and are not degenerate.
        let (lo, hi) = wilson(0, 20);
        assert!(lo == 0.0 && (hi - 0.1611).abs() < 1e-3, "{hi}");
        let (lo, hi) = wilson(20, 20);
        assert!((lo - 0.8389).abs() < 1e-3 && hi == 1.0, "{lo}");
    }

    #[test]
    fn summary_groups_by_task_and_pools_overall() {
        let tasks = vec!["a".to_string(), "b".to_string()];
        let eps = vec![
            ep("b", 1, false),
            ep("a", 0, true),
            ep("b", 0, true),
            ep("a", 1, true),
        ];
        let info = summarise(&tasks, &eps, serde_json::json!({}));
        assert_eq!(info.per_task["a"].rate.successes, 2);
        assert_eq!(info.per_task["b"].rate.pc_success, 50.0);
        assert_eq!(info.per_task["b"].mean_steps_to_success, Some(50.0));
        assert_eq!(info.overall.rate.successes, 3);
        assert_eq!(info.overall.mean_task_pc_success, 75.0);
        let order: Vec<(&str, i64)> = info
            .per_episode
            .iter()
            .map(|e| (e.task.as_str(), e.episode))
            .collect();
        assert_eq!(order, [("a", 0), ("a", 1), ("b", 0), ("b", 1)]);
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_a_bad_middle_line_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.jsonl");
        let line = serde_json::to_string(&ep("a", 0, true)).unwrap();
        std::fs::write(&p, format!("{line}\n{{\"task\": \"a\", \"epi")).unwrap();
        assert_eq!(read_results(&p).unwrap().len(), 1);
        std::fs::write(&p, format!("oops\n{line}\n")).unwrap();
        assert!(read_results(&p).unwrap_err().to_string().contains("line 1"));
    }
}
