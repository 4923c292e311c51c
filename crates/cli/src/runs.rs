//! Many `leaseway run`s at once, each a process of its own (SUMO's state is per
//! process): the seeds of a sweep, the cells of a demand study.

use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Mutex;

/// One run: its `leaseway` arguments and the directory its outputs and `run.log` go to.
pub struct Job {
    /// The arguments after the binary (`run SCENARIO --out DIR ...`).
    pub args: Vec<String>,
    /// Where `run.log` goes (the run's `--out`).
    pub dir: PathBuf,
    /// Shown on the progress bar when it ends.
    pub label: String,
}

/// Runs every job, `threads` at once, ticking `bar` as each ends; the exit status of
/// each, in the jobs' order (2 where it could not start).
pub fn run_all(jobs: &[Job], threads: usize, bar: &indicatif::ProgressBar) -> Result<Vec<i32>> {
    let exe = std::env::current_exe().context("finding the leaseway binary")?;
    let queue = Mutex::new((0..jobs.len()).collect::<VecDeque<usize>>());
    let exits = Mutex::new(vec![2; jobs.len()]);
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, jobs.len().max(1)) {
            s.spawn(|| loop {
                let Some(i) = lock(&queue).pop_front() else {
                    return;
                };
                let job = &jobs[i];
                let _ = std::fs::create_dir_all(&job.dir);
                let exit = std::fs::File::create(job.dir.join("run.log"))
                    .and_then(|log| {
                        let err = log.try_clone()?;
                        std::process::Command::new(&exe)
                            .args(&job.args)
                            .stdout(log)
                            .stderr(err)
                            .status()
                    })
                    .map_or(2, |st| st.code().unwrap_or(2));
                bar.set_message(format!("{}: exit {exit}", job.label));
                bar.inc(1);
                lock(&exits)[i] = exit;
            });
        }
    });
    Ok(exits.into_inner().unwrap_or_else(|p| p.into_inner()))
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The number of runs at once: `--jobs`, else one per core.
pub fn threads(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

/// A progress bar over `n` runs, `what` naming them.
pub fn bar(n: usize, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} [{{bar:30}}] {{pos}}/{{len}} runs, {{elapsed}} ({{eta}} left) {{msg}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}
