//! `foresight eval`: closed-loop success rates on Meta-World through the real graph.
//!
//! One `dora run` of `dataflows/eval.yml` per task (sim → depth-annotator → policy
//! → actuator → sim, in lock-step). The sim places each episode from the chosen
//! seed stream, ends it at the first success or at `--max-steps`, and appends its
//! outcome to the task's `results.jsonl`; the recorder and viewer keep the first
//! `--record` episodes. A task whose results are complete is skipped, so an
//! interrupted evaluation resumes. `eval.json` follows LeRobot's `eval_info.json`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use candle_core::Device;
use eyre::{Result, WrapErr, bail};
use foresight_model::checkpoint;
use foresight_model::language::Language;
use foresight_model::processor::Vision;
use indicatif::{ProgressBar, ProgressStyle};

use crate::dataflow::{
    append_args, replace_arg, require_binaries, rewrite, run_polling, say, set_env,
};
use crate::eval_report::{EpisodeResult, read_results, summarise};
use crate::tasks::Selection;

/// Settings of `foresight eval`.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// A checkpoint folder from `foresight train`.
    #[arg(long, default_value = "recordings/policy-small")]
    pub checkpoint: PathBuf,
    /// Tasks, episodes per task and first seed.
    #[command(flatten)]
    pub select: Selection,
    /// Seed stream: `eval` for reported numbers, `validation` to choose checkpoints.
    #[arg(long, default_value = "eval", value_parser = ["eval", "validation"])]
    pub stream: String,
    /// Output folder: eval.json, and per task results.jsonl, session.mcap, session.rrd.
    #[arg(long)]
    pub out: PathBuf,
    /// Steps per episode at most (DP3's protocol: 200).
    #[arg(long, default_value_t = 200)]
    pub max_steps: usize,
    /// Episodes per task kept as MCAP and rerun recordings.
    #[arg(long, default_value_t = 2)]
    pub record: usize,
    /// Folder of the frozen encoders' weights.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Cameras the policy reads, main view first.
    #[arg(long, default_value = "corner,gripperPOV")]
    pub cameras: String,
    /// What the policy executes of its chunks: `receding` or `ensemble` (ACT's).
    #[arg(long, default_value = "receding", value_parser = ["receding", "ensemble"])]
    pub execution: String,
}

/// Fail before any graph starts when the checkpoint or an encoder is missing:
/// the error names the file.
fn check_inputs(a: &EvalArgs) -> Result<()> {
    let ck = checkpoint::load(&a.checkpoint, &Device::Cpu)
        .wrap_err_with(|| format!("--checkpoint {}", a.checkpoint.display()))?;
    Vision::load(ck.config.vision, &a.models, &Device::Cpu)
        .wrap_err_with(|| format!("--models {}: vision encoder", a.models.display()))?;
    Language::load(ck.config.language, &a.models, &Device::Cpu)
        .wrap_err_with(|| format!("--models {}: language encoder", a.models.display()))?;
    Ok(())
}

fn absolute(p: &Path) -> Result<PathBuf> {
    p.canonicalize()
        .wrap_err_with(|| format!("{} does not exist", p.display()))
}

/// Evaluate one task into `dir`; returns its episodes.
fn eval_task(
    a: &EvalArgs,
    task: &str,
    dir: &Path,
    bar: &ProgressBar,
    base: u64,
) -> Result<Vec<EpisodeResult>> {
    let results = dir.join("results.jsonl");
    let done = read_results(&results)?;
    if done.len() >= a.select.episodes {
        say(
            bar,
            format!(
                "{task}: {} episodes already in {}; skipped",
                done.len(),
                results.display()
            ),
        );
        return Ok(done.into_iter().take(a.select.episodes).collect());
    }
    // A half-finished task is run again whole: its episodes must come from one run.
    for f in [
        "results.jsonl",
        "session.mcap",
        "session.rrd",
        "policy.json",
    ] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    let (ckpt, models) = (absolute(&a.checkpoint)?, absolute(&a.models)?);
    let out = |f: &str| dir.join(f).to_string_lossy().into_owned();
    let doc = rewrite("dataflows/eval.yml", |id, node| match id {
        "sim" => {
            set_env(node, "TASK", task);
            set_env(node, "EPISODES", &a.select.episodes.to_string());
            set_env(node, "SEED", &a.select.seed.to_string());
            set_env(node, "SEED_STREAM", &a.stream);
            set_env(node, "MAX_STEPS", &a.max_steps.to_string());
            set_env(node, "RESULTS", &out("results.jsonl"));
        }
        "policy" => {
            replace_arg(node, "../recordings/policy-small", &ckpt.to_string_lossy());
            replace_arg(
                node,
                "--models ../models",
                &format!("--models {}", models.display()),
            );
            replace_arg(node, "corner,gripperPOV", &a.cameras);
            replace_arg(node, "../out/eval/policy.json", &out("policy.json"));
            append_args(node, &format!("--execution {}", a.execution));
        }
        "recorder" => {
            replace_arg(node, "../out/eval/session.mcap", &out("session.mcap"));
            replace_arg(node, "--episodes 2", &format!("--episodes {}", a.record));
        }
        "viewer" => {
            replace_arg(node, "../out/eval/session.rrd", &out("session.rrd"));
            replace_arg(node, "--episodes 2", &format!("--episodes {}", a.record));
        }
        _ => {}
    })?;
    // A step of the small policy with the sim takes well under 0.1 s; allow 0.5 s.
    let limit = Duration::from_secs(120 + (a.select.episodes * a.max_steps) as u64 / 2);
    run_polling(&doc, dir, limit, || {
        if let Ok(rows) = read_results(&results) {
            let wins = rows.iter().filter(|r| r.success).count();
            bar.set_position(base + rows.len() as u64);
            bar.set_message(format!("{task}: {wins}/{} succeeded", rows.len()));
        }
    })
    .wrap_err_with(|| {
        format!(
            "evaluating {task} (log: {})",
            dir.join("dora.log").display()
        )
    })?;
    let rows = read_results(&results)?;
    if rows.len() < a.select.episodes {
        bail!(
            "{task}: the graph ended after {} of {} episodes (log: {})",
            rows.len(),
            a.select.episodes,
            dir.join("dora.log").display()
        );
    }
    Ok(rows)
}

/// Run `foresight eval`; returns the path of `eval.json`.
pub fn run(a: &EvalArgs) -> Result<PathBuf> {
    let tasks = crate::tasks::resolve(&a.select.tasks)?;
    require_binaries(&[
        "depth-annotator",
        "policy",
        "actuator",
        "recorder",
        "viewer",
    ])?;
    check_inputs(a)?;
    if a.select.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    std::fs::create_dir_all(&a.out).wrap_err_with(|| format!("creating {}", a.out.display()))?;
    let out = absolute(&a.out)?;
    let bar = ProgressBar::new((tasks.len() * a.select.episodes) as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "eval [{elapsed_precise}<{eta_precise}] {bar:30} {pos}/{len} episodes {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut all = Vec::new();
    for (i, task) in tasks.iter().enumerate() {
        let dir = out.join(task);
        std::fs::create_dir_all(&dir)?;
        let rows = eval_task(a, task, &dir, &bar, (i * a.select.episodes) as u64)?;
        let wins = rows.iter().filter(|r| r.success).count();
        say(&bar, format!("{task}: {wins}/{} successes", rows.len()));
        all.extend(rows);
    }
    bar.finish_and_clear();
    let settings = serde_json::json!({
        "checkpoint": a.checkpoint,
        "tasks": tasks,
        "episodes": a.select.episodes,
        "seed": a.select.seed,
        "stream": a.stream,
        "max_steps": a.max_steps,
        "cameras": a.cameras,
        "execution": a.execution,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    });
    let info = summarise(&tasks, &all, settings);
    let path = out.join("eval.json");
    std::fs::write(&path, serde_json::to_string_pretty(&info)?)
        .wrap_err_with(|| format!("writing {}", path.display()))?;
    let png = out.join("eval.png");
    if let Err(e) = crate::eval_plot::plot_success(&info, &tasks, &png) {
        eprintln!("warning: no {}: {e}", png.display());
    }
    println!("task                 success   95 % Wilson     mean steps to success");
    for (task, t) in &info.per_task {
        println!(
            "{task:<20} {:>3}/{:<3}  [{:>5.1}, {:>5.1}] %  {}",
            t.rate.successes,
            t.rate.n,
            t.rate.ci_low,
            t.rate.ci_high,
            t.mean_steps_to_success
                .map_or("-".to_string(), |s| format!("{s:.1}"))
        );
    }
    let o = &info.overall;
    println!(
        "overall: {}/{} ({:.1} %, [{:.1}, {:.1}]); mean of tasks {:.1} %; written to {} and eval.png",
        o.rate.successes,
        o.rate.n,
        o.rate.pc_success,
        o.rate.ci_low,
        o.rate.ci_high,
        o.mean_task_pc_success,
        path.display()
    );
    Ok(path)
}
