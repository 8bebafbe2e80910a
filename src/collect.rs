//! `foresight collect`: successful expert demonstrations per task, one MCAP each.
//!
//! Runs `dataflows/collect.yml` under dora once per task, with the sim placing
//! objects from the collection seed stream and stopping after `--episodes`
//! successes (failures are kept in the file, flagged, and skipped by training;
//! attempts are capped at twice the target plus ten). A task whose session already
//! holds enough successes is skipped, so an interrupted collection resumes.

use std::path::{Path, PathBuf};
use std::time::Duration;

use eyre::{Result, WrapErr, bail};
use foresight_recording::Session;
use indicatif::{ProgressBar, ProgressStyle};

use crate::dataflow::{replace_arg, require_binaries, rewrite, run_polling, say, set_env};
use crate::eval_report::read_results;
use crate::tasks::Selection;

/// Settings of `foresight collect`.
#[derive(Debug, clap::Args)]
pub struct CollectArgs {
    /// Tasks, episodes per task and first seed.
    #[command(flatten)]
    pub select: Selection,
    /// Output folder: `<task>.mcap` per task.
    #[arg(long)]
    pub out: PathBuf,
    /// Image size in pixels (square, both cameras).
    #[arg(long, default_value_t = 128)]
    pub size: u32,
}

/// Successful episodes in a finished session (0 when absent or unreadable).
fn successes_in(path: &Path) -> usize {
    Session::open_intact(path)
        .map(|s| {
            s.info
                .episodes
                .iter()
                .filter(|e| e.success == Some(true))
                .count()
        })
        .unwrap_or(0)
}

/// Run `foresight collect`.
pub fn run(a: &CollectArgs) -> Result<()> {
    let tasks = crate::tasks::resolve(&a.select.tasks)?;
    require_binaries(&["actuator", "recorder"])?;
    if a.select.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    std::fs::create_dir_all(&a.out).wrap_err_with(|| format!("creating {}", a.out.display()))?;
    let out = a.out.canonicalize()?;
    let bar = ProgressBar::new((tasks.len() * a.select.episodes) as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "collect [{elapsed_precise}<{eta_precise}] {bar:30} {pos}/{len} demos {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for (i, task) in tasks.iter().enumerate() {
        let session = out.join(format!("{task}.mcap"));
        let done = successes_in(&session);
        if done >= a.select.episodes {
            say(
                &bar,
                format!(
                    "{task}: {} has {done} successful demos already; skipped",
                    session.display()
                ),
            );
            bar.inc(a.select.episodes as u64);
            continue;
        }
        let work = out.join(format!(".{task}.work"));
        let _ = std::fs::remove_dir_all(&work);
        std::fs::create_dir_all(&work)?;
        let results = work.join("results.jsonl");
        let partial = work.join("session.mcap");
        let attempts = 2 * a.select.episodes + 10;
        let doc = rewrite("dataflows/collect.yml", |id, node| match id {
            "sim" => {
                set_env(node, "TASK", task);
                set_env(node, "EPISODES", &attempts.to_string());
                set_env(node, "SUCCESSES", &a.select.episodes.to_string());
                set_env(node, "SEED", &a.select.seed.to_string());
                set_env(node, "SEED_STREAM", "collect");
                set_env(node, "WIDTH", &a.size.to_string());
                set_env(node, "HEIGHT", &a.size.to_string());
                set_env(node, "RESULTS", &results.to_string_lossy());
            }
            "expert" => set_env(node, "TASK", task),
            "recorder" => replace_arg(
                node,
                "../recordings/pick-place-v3.mcap",
                &partial.to_string_lossy(),
            ),
            _ => {}
        })?;
        let base = (i * a.select.episodes) as u64;
        // Expert episodes take at most 500 steps at about 30 steps/s.
        let limit = Duration::from_secs(120 + 20 * attempts as u64);
        run_polling(&doc, &work, limit, || {
            if let Ok(rows) = read_results(&results) {
                let wins = rows
                    .iter()
                    .filter(|r| r.success)
                    .count()
                    .min(a.select.episodes);
                bar.set_position(base + wins as u64);
                bar.set_message(format!(
                    "{task}: {wins} of {} attempts succeeded",
                    rows.len()
                ));
            }
        })
        .wrap_err_with(|| {
            format!(
                "collecting {task} (log: {})",
                work.join("dora.log").display()
            )
        })?;
        let got = successes_in(&partial);
        if got < a.select.episodes {
            bail!(
                "{task}: only {got} successful demos in {attempts} attempts (kept in {}); the expert fails this task too often",
                partial.display()
            );
        }
        std::fs::rename(&partial, &session)
            .wrap_err_with(|| format!("moving {} to {}", partial.display(), session.display()))?;
        let _ = std::fs::remove_dir_all(&work);
        bar.set_position(base + a.select.episodes as u64);
        say(
            &bar,
            format!("{task}: {got} successful demos in {}", session.display()),
        );
    }
    bar.finish_with_message("done");
    Ok(())
}
