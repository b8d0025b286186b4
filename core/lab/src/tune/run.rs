//! The tuning loop: ask a generation, evaluate every (candidate, repeat) in parallel, reduce
//! in index order, tell, checkpoint — so the result depends on the seed only, never on the
//! thread count.

use std::path::Path;

use coflyers_sim::record::Averages;
use coflyers_sim::scenario::Override;
use rayon::prelude::*;

use super::checkpoint::{self, CHECKPOINT_FILE};
use super::cmaes::Cmaes;
use super::config::TuneConfig;
use super::convergence_plot::{CONVERGENCE_FILE, convergence};
use super::error::TuneError;
use super::history::{Candidate, History};
use super::history_csv::{self, HISTORY_FILE};
use super::overlay::{self, OVERLAY_FILE};
use super::place;
use super::space;
use crate::plot::PlotSize;

/// Runs one simulation: the overrides to apply (on top of the file's `set`) and the scenario
/// seed; returns the run's averages (`fitness` first). Called from several threads at once.
pub type Evaluate<'a> = dyn Fn(&[Override], u64) -> Result<Averages, String> + Sync + 'a;

/// Told about progress; called from worker threads, hence `Sync`.
pub trait TuneObserver: Sync {
    /// One simulation finished.
    fn evaluated(&self) {}
    /// A generation finished (also for each generation replayed from a checkpoint).
    fn generation(&self, _history: &History) {}
}

/// An observer that ignores everything.
pub struct Quiet;
impl TuneObserver for Quiet {}

/// How far a call to [`tune`] goes.
#[derive(Clone, Copy, Debug, Default)]
pub struct TuneOptions {
    /// Continue from `checkpoint.json` in the output directory.
    pub resume: bool,
    /// Stop after this many new generations (the run can be resumed later).
    pub stop_after: Option<usize>,
}

/// The result of [`tune`].
#[derive(Clone, Debug)]
pub struct TuneOutcome {
    pub history: History,
    /// `max_generations` reached (false when stopped early by `stop_after`).
    pub finished: bool,
}

/// Tunes `config` with `evaluate`, writing `checkpoint.json`, `history.csv` and `overlay.toml`
/// into `dir` after every generation and `convergence.png` at the end.
pub fn tune(
    config: &TuneConfig,
    evaluate: &Evaluate<'_>,
    dir: &Path,
    options: TuneOptions,
    observer: &dyn TuneObserver,
) -> Result<TuneOutcome, TuneError> {
    let mean = config
        .parameters
        .iter()
        .map(|p| p.start.map_or(0.5, |s| space::to_unit(s, p.lower, p.upper)))
        .collect();
    let mut es = Cmaes::new(mean, config.sigma0, config.population, config.seed);
    let mut history = History::default();
    let fingerprint = config.fingerprint();
    if options.resume {
        let path = dir.join(CHECKPOINT_FILE);
        let recorded = checkpoint::read(&path, &fingerprint)?;
        for (g, generation) in recorded.into_iter().enumerate() {
            let params = candidates(config, &mut es);
            let same = generation.len() == params.len()
                && generation.iter().zip(&params).all(|(r, p)| {
                    r.0.len() == p.len()
                        && r.0.iter().zip(p).all(|(a, b)| a.to_bits() == b.to_bits())
                });
            if !same {
                return Err(TuneError::Resume {
                    file: path,
                    message: format!("generation {g} does not replay to the recorded candidates"),
                });
            }
            let cands = reduce(
                config,
                g,
                params,
                generation.into_iter().map(|r| r.1).collect(),
            );
            es.tell(&cands.iter().map(|c| c.statistic).collect::<Vec<_>>());
            history.generations.push(cands);
            observer.generation(&history);
        }
    }
    let mut new = 0;
    while history.generations.len() < config.max_generations
        && options.stop_after.is_none_or(|s| new < s)
    {
        let g = history.generations.len();
        let params = candidates(config, &mut es);
        let fitness = evaluate_all(config, evaluate, g, &params, observer)?;
        let cands = reduce(config, g, params, fitness);
        es.tell(&cands.iter().map(|c| c.statistic).collect::<Vec<_>>());
        history.generations.push(cands);
        new += 1;
        write_generation(config, dir, &fingerprint, &history)?;
        observer.generation(&history);
    }
    let finished = history.generations.len() >= config.max_generations;
    if finished && !history.generations.is_empty() {
        convergence(
            &dir.join(CONVERGENCE_FILE),
            &format!("tune {} — convergence", config.name),
            &format!("{} F", config.statistic.name()),
            &history,
            PlotSize::WIDE,
        )?;
    }
    Ok(TuneOutcome { history, finished })
}

/// The next generation's parameter values.
fn candidates(config: &TuneConfig, es: &mut Cmaes) -> Vec<Vec<f64>> {
    es.ask()
        .into_iter()
        .map(|u| {
            u.iter()
                .zip(&config.parameters)
                .map(|(&u, p)| space::to_value(u, p.lower, p.upper))
                .collect()
        })
        .collect()
}

/// Every (candidate, repeat) in parallel; results in index order.
fn evaluate_all(
    config: &TuneConfig,
    evaluate: &Evaluate<'_>,
    generation: usize,
    params: &[Vec<f64>],
    observer: &dyn TuneObserver,
) -> Result<Vec<Vec<f64>>, TuneError> {
    let k = config.repeats;
    let jobs: Vec<(usize, usize)> = (0..params.len())
        .flat_map(|c| (0..k).map(move |r| (c, r)))
        .collect();
    let results: Vec<Result<f64, TuneError>> = jobs
        .par_iter()
        .map(|&(c, r)| {
            let overrides: Vec<Override> = config
                .set
                .iter()
                .cloned()
                .chain(
                    config
                        .parameters
                        .iter()
                        .zip(&params[c])
                        .map(|(p, &v)| Override::new(p.name.clone(), place::number(v))),
                )
                .collect();
            let out = evaluate(&overrides, config.repeat_seed + r as u64)
                .map(|a| a.fitness)
                .map_err(|message| TuneError::Evaluation {
                    generation,
                    candidate: c,
                    repeat: r,
                    message,
                });
            observer.evaluated();
            out
        })
        .collect();
    let mut fitness = vec![Vec::with_capacity(k); params.len()];
    for ((c, _), f) in jobs.into_iter().zip(results) {
        fitness[c].push(f?);
    }
    Ok(fitness)
}

/// Candidates with their statistic.
fn reduce(
    config: &TuneConfig,
    generation: usize,
    params: Vec<Vec<f64>>,
    fitness: Vec<Vec<f64>>,
) -> Vec<Candidate> {
    params
        .into_iter()
        .zip(fitness)
        .enumerate()
        .map(|(index, (params, fitness))| Candidate {
            generation,
            index,
            statistic: config.statistic.of(&fitness),
            params,
            fitness,
        })
        .collect()
}

/// Checkpoint, history and the best-so-far overlay.
fn write_generation(
    config: &TuneConfig,
    dir: &Path,
    fingerprint: &str,
    history: &History,
) -> Result<(), TuneError> {
    checkpoint::write(&dir.join(CHECKPOINT_FILE), fingerprint, history)?;
    history_csv::write(&dir.join(HISTORY_FILE), config, history)?;
    if let Some(best) = history.best() {
        let header = vec![
            format!(
                "Best of tune `{}` after {} generations: generation {}, candidate {}, {} F = {}",
                config.name,
                history.generations.len(),
                best.generation,
                best.index,
                config.statistic.name(),
                best.statistic
            ),
            format!(
                "Apply with: coflyers sim {} --overlay overlay.toml",
                config.scenario.display()
            ),
        ];
        let values: Vec<(String, f64)> = config
            .parameters
            .iter()
            .zip(&best.params)
            .map(|(p, &v)| (p.name.clone(), v))
            .collect();
        overlay::write(&dir.join(OVERLAY_FILE), &header, &values)?;
    }
    Ok(())
}
