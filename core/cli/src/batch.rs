//! `coflyers batch BATCH.toml`: a parameter sweep, in parallel, shardable; and
//! `coflyers batch merge OUT.csv SHARD.csv...`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use coflyers_lab::batch::heatmap::{HEATMAP_FILE, heatmap};
use coflyers_lab::batch::results_csv::{
    RESULTS_FILE, TIMINGS_FILE, read_point_fitness, write_results, write_timings,
};
use coflyers_lab::batch::{BatchConfig, BatchObserver, BatchRow, Shard, merge, run_batch};
use indicatif::{ProgressBar, ProgressStyle};

use crate::evaluate::Evaluator;
use crate::tune::in_pool;

/// Arguments of `coflyers batch`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    pub command: Option<BatchCommand>,
    /// BATCH file, e.g. configs/batch_noise_upper.toml.
    #[arg(required = true)]
    pub batch: Option<PathBuf>,
    /// Run only slice K of N (runs with index mod N == K-1), e.g. --shard 2/8.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Directory under which `batch-<name>-<time>/` is created.
    #[arg(long, default_value = "runs")]
    pub out: PathBuf,
    /// Write into exactly this directory instead (created if missing), e.g. for shards.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Subcommands of `coflyers batch`.
#[derive(Subcommand)]
pub enum BatchCommand {
    /// Merge shard CSVs into the table an unsharded run writes.
    Merge(MergeArgs),
}

/// Arguments of `coflyers batch merge`.
#[derive(Args)]
pub struct MergeArgs {
    /// The merged results CSV to write.
    pub out: PathBuf,
    /// The shards' results CSVs.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The BATCH file: checks that every run is present and draws the heat map beside OUT.
    #[arg(long, value_name = "BATCH.toml")]
    pub config: Option<PathBuf>,
    /// Expected number of runs (default: from --config, else the largest run + 1).
    #[arg(long)]
    pub total: Option<usize>,
}

struct Bar(ProgressBar);

impl BatchObserver for Bar {
    fn evaluated(&self, _row: &BatchRow) {
        self.0.inc(1);
    }
}

/// Runs the `batch` subcommand.
pub fn run(args: BatchArgs) -> Result<()> {
    if let Some(BatchCommand::Merge(m)) = args.command {
        return run_merge(m);
    }
    let file = args.batch.context("a BATCH file is required")?;
    let config = BatchConfig::from_file(&file)?;
    let shard: Shard = match &args.shard {
        Some(s) => s.parse()?,
        None => Shard::ALL,
    };
    let evaluator = Evaluator::new(&config.scenario)?;
    config.check_params(|name, values| {
        values
            .iter()
            .try_for_each(|&v| evaluator.check(&config.set, name, v))
    })?;
    let dir = match &args.dir {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => {
            let name = if shard == Shard::ALL {
                format!("batch-{}", config.name)
            } else {
                format!(
                    "batch-{}-shard{}of{}",
                    config.name, shard.index, shard.count
                )
            };
            coflyers_lab::run_dir::create(&args.out, &name)
                .with_context(|| format!("creating a run directory under {}", args.out.display()))?
        }
    };
    std::fs::copy(&file, dir.join("batch.toml"))
        .with_context(|| format!("copying {} into {}", file.display(), dir.display()))?;
    let runs = coflyers_lab::batch::shard_runs(&config, shard).len();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(runs as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    let observer = Bar(bar);
    let eval = |o: &[_], seed| evaluator.evaluate(o, seed);
    // Ctrl-C / SIGTERM: the running simulations stop within a few steps, the rest at once.
    crate::interrupt::install();
    let t0 = std::time::Instant::now();
    let result = in_pool(args.threads, || run_batch(&config, &eval, shard, &observer))??;
    let wall = t0.elapsed().as_secs_f64();
    observer.0.finish_and_clear();
    write_results(&dir.join(RESULTS_FILE), &config, &result)?;
    write_timings(&dir.join(TIMINGS_FILE), &result)?;
    if shard == Shard::ALL {
        let cells: Vec<(usize, f64)> = result.rows.iter().map(|r| (r.point, r.fitness)).collect();
        if let Err(e) = heatmap(&dir.join(HEATMAP_FILE), &config, &cells) {
            eprintln!("warning: {e}");
        }
    }
    let cpu: f64 = result.rows.iter().map(|r| r.wall_s).sum();
    println!(
        "{} runs (shard {shard}) in {wall:.1} s wall, {cpu:.1} s summed over runs",
        result.rows.len()
    );
    println!("results in {}", dir.display());
    Ok(())
}

fn run_merge(m: MergeArgs) -> Result<()> {
    let config = m
        .config
        .as_deref()
        .map(BatchConfig::from_file)
        .transpose()?;
    let total = m.total.or(config.as_ref().map(BatchConfig::total_runs));
    let n = merge(&m.out, &m.shards, total)?;
    println!("{n} runs merged into {}", m.out.display());
    if let Some(config) = &config {
        let cells = read_point_fitness(&m.out)?;
        let png = m.out.with_file_name(HEATMAP_FILE);
        if heatmap(&png, config, &cells)?.is_some() {
            println!("heat map in {}", png.display());
        }
    }
    Ok(())
}
