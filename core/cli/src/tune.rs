//! `coflyers tune TUNE.toml`: CMA-ES over scenario parameters, in parallel, resumable.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use coflyers_lab::tune::{History, TuneConfig, TuneObserver, TuneOptions, tune};
use indicatif::{ProgressBar, ProgressStyle};

use crate::evaluate::Evaluator;

/// Arguments of `coflyers tune`.
#[derive(Args)]
pub struct TuneArgs {
    /// TUNE file, e.g. configs/tune_vasarhelyi.toml.
    pub tune: PathBuf,
    /// Directory under which `tune-<name>-<time>/` is created.
    #[arg(long, default_value = "runs")]
    pub out: PathBuf,
    /// Continue the run in this directory from its checkpoint.json.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Stop after this many new generations (resume later with --resume).
    #[arg(long, value_name = "N")]
    pub stop_after: Option<usize>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

struct Bar(ProgressBar);

impl TuneObserver for Bar {
    fn evaluated(&self) {
        self.0.inc(1);
    }
    fn generation(&self, history: &History) {
        self.0.set_position(history.evaluations() as u64);
        if let Some(b) = history.best() {
            self.0.set_message(format!(
                "generation {}, best {:.5}",
                history.generations.len(),
                b.statistic
            ));
        }
    }
}

/// Builds a pool of `threads` workers, or uses rayon's global pool.
pub fn in_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    match threads {
        None => Ok(f()),
        Some(n) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .context("starting the worker threads")?
            .install(f)),
    }
}

/// Runs the `tune` subcommand.
pub fn run(args: TuneArgs) -> Result<()> {
    let config = TuneConfig::from_file(&args.tune)?;
    let evaluator = Evaluator::new(&config.scenario)?;
    config.check_params(|name, lo, hi| evaluator.check_bounds(&config.set, name, lo, hi))?;
    let dir = match &args.resume {
        Some(dir) => dir.clone(),
        None => {
            let dir = coflyers_lab::run_dir::create(&args.out, &format!("tune-{}", config.name))
                .with_context(|| {
                    format!("creating a run directory under {}", args.out.display())
                })?;
            std::fs::copy(&args.tune, dir.join("tune.toml")).with_context(|| {
                format!("copying {} into {}", args.tune.display(), dir.display())
            })?;
            dir
        }
    };
    let total = config.max_generations * config.population * config.repeats;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(total as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} simulations (eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    let observer = Bar(bar);
    let options = TuneOptions {
        resume: args.resume.is_some(),
        stop_after: args.stop_after,
    };
    // Ctrl-C / SIGTERM: the running simulations stop within a few steps, the rest at once;
    // the generations written so far can be resumed.
    crate::interrupt::install();
    let eval = |o: &[_], seed| evaluator.evaluate(o, seed);
    let outcome = in_pool(args.threads, || {
        tune(&config, &eval, &dir, options, &observer)
    })??;
    observer.0.finish_and_clear();
    let h = &outcome.history;
    if let Some(best) = h.best() {
        println!(
            "best {} F = {:.6} (generation {}, candidate {}) after {} simulations",
            config.statistic.name(),
            best.statistic,
            best.generation,
            best.index,
            h.evaluations()
        );
        for (p, v) in config.parameters.iter().zip(&best.params) {
            println!("  {:<32} = {v:.6}", p.name);
        }
    }
    if !outcome.finished {
        println!(
            "stopped after {} of {} generations; continue with --resume {}",
            h.generations.len(),
            config.max_generations,
            dir.display()
        );
    }
    println!("results in {}", dir.display());
    Ok(())
}
