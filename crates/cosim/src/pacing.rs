//! Real-time pacing of a run (on whenever it has physical cars), and a probe that tells the
//! steps leaseway made late from the ones the machine made late.
//!
//! Step k's work must end by start + k * step. A step can miss that because its own work
//! took too long, or because the process did not get the CPU: on a small VM the vCPUs are
//! now and then not run at all (here an idle machine wakes a 10 ms sleep up to 100 ms
//! late, some 20 times a minute). To tell the two apart the pacer runs a probe thread that
//! does nothing but sleep `PROBE_SLEEP` at a time; a wake-up more than `STALL` late means
//! nothing of the process could run then. A late step that would have been on time without
//! the stalls within its span (from the deadline before it to its end) is counted
//! `late_from_machine`.

use leaseway_agent::stats::percentile;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the probe sleeps each time.
const PROBE_SLEEP: Duration = Duration::from_millis(5);
/// A probe wake-up this much past its time is a stall of the machine.
const STALL: Duration = Duration::from_millis(20);

/// Real-time pacing of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RealtimeReport {
    /// Steps run.
    pub steps: u64,
    /// Steps whose work ended after their deadline.
    pub late_steps: u64,
    /// The latest one, ms past its deadline.
    pub max_late_ms: f64,
    /// Work per step, 99th percentile, ms (the budget is the step).
    pub step_work_ms_p99: f64,
    /// Of the late steps, those whose own work took longer than a step; the others
    /// started late (the process woke from its wait late, or the step before overran).
    pub late_from_work: u64,
    /// The longest the process woke past a deadline it slept for, ms (the machine's
    /// scheduling, not leaseway's work).
    pub max_wake_delay_ms: f64,
    /// Of the late steps, those that would have been on time without the time the probe
    /// thread (it only sleeps) was held up 20 ms or more within them: the process did not
    /// get the CPU, whatever its work.
    pub late_from_machine: u64,
    /// Probe wake-ups 20 ms or more late over the run (the machine's stalls).
    pub machine_stalls: u64,
    /// The longest, ms.
    pub machine_stall_max_ms: f64,
}

/// A thread that sleeps and records when it woke late.
struct StallProbe {
    stalls: Arc<Mutex<Vec<(Instant, Instant)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl StallProbe {
    fn start() -> StallProbe {
        let stalls = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (stalls.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("stall-probe".into())
            .spawn(move || {
                while !st.load(Ordering::Relaxed) {
                    let due = Instant::now() + PROBE_SLEEP;
                    std::thread::sleep(PROBE_SLEEP);
                    let woke = Instant::now();
                    if woke.saturating_duration_since(due) >= STALL {
                        s.lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((due, woke));
                    }
                }
            })
            .ok();
        StallProbe {
            stalls,
            stop,
            thread,
        }
    }
    /// How long the stalls within `from..to` lasted, clipped to it.
    fn stalled_within(&self, from: Instant, to: Instant) -> Duration {
        let s = self.stalls.lock().unwrap_or_else(|e| e.into_inner());
        s.iter()
            .rev()
            .take_while(|(_, b)| *b > from)
            .map(|(a, b)| (*b).min(to).saturating_duration_since((*a).max(from)))
            .sum()
    }
    fn summary(&self) -> (u64, f64) {
        let s = self.stalls.lock().unwrap_or_else(|e| e.into_inner());
        let max = s
            .iter()
            .map(|(a, b)| b.duration_since(*a).as_secs_f64() * 1e3)
            .fold(0.0, f64::max);
        (s.len() as u64, max)
    }
}

impl Drop for StallProbe {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Paces steps to the wall clock: step k's work must end by start + k * step.
pub struct Pacer {
    start: Instant,
    step_s: f64,
    k: u64,
    work_started: Instant,
    work_ms: Vec<f64>,
    report: RealtimeReport,
    probe: StallProbe,
    /// Each late step's span and lateness.
    late: Vec<(Instant, Instant, Duration)>,
}

impl Pacer {
    /// Starts now.
    pub fn new(step_s: f64) -> Pacer {
        let now = Instant::now();
        Pacer {
            start: now,
            step_s,
            k: 0,
            work_started: now,
            work_ms: Vec::new(),
            report: RealtimeReport::default(),
            probe: StallProbe::start(),
            late: Vec::new(),
        }
    }
    fn deadline(&self, k: u64) -> Instant {
        self.start + Duration::from_secs_f64(k as f64 * self.step_s)
    }
    /// A step's work begins.
    pub fn begin(&mut self) {
        self.work_started = Instant::now();
    }
    /// A step's work is done: counts it late or waits for the next deadline.
    pub fn end(&mut self) {
        self.k += 1;
        self.report.steps += 1;
        self.work_ms
            .push(self.work_started.elapsed().as_secs_f64() * 1e3);
        let deadline = self.deadline(self.k);
        let now = Instant::now();
        match deadline.checked_duration_since(now) {
            Some(wait) => {
                std::thread::sleep(wait);
                let woke = Instant::now()
                    .saturating_duration_since(deadline)
                    .as_secs_f64()
                    * 1e3;
                self.report.max_wake_delay_ms = self.report.max_wake_delay_ms.max(woke);
            }
            None => {
                self.report.late_steps += 1;
                self.report.max_late_ms = self
                    .report
                    .max_late_ms
                    .max(now.duration_since(deadline).as_secs_f64() * 1e3);
                if self.work_ms.last().is_some_and(|w| *w > self.step_s * 1e3) {
                    self.report.late_from_work += 1;
                }
                // Its span: from the deadline it was due to start at (or its actual start,
                // if it started earlier) to now.
                let from = self.deadline(self.k - 1).min(self.work_started);
                // Judged in `report`: the probe records a stall when it wakes, which may be
                // after this thread has.
                self.late.push((from, now, now.duration_since(deadline)));
            }
        }
    }
    /// The report.
    pub fn report(&self) -> RealtimeReport {
        let (machine_stalls, machine_stall_max_ms) = self.probe.summary();
        let late_from_machine = self
            .late
            .iter()
            .filter(|(from, to, late)| self.probe.stalled_within(*from, *to) >= *late)
            .count() as u64;
        RealtimeReport {
            late_from_machine,
            step_work_ms_p99: percentile(&self.work_ms, 0.99),
            machine_stalls,
            machine_stall_max_ms,
            ..self.report.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_whose_work_overruns_is_late_from_its_work() {
        let mut p = Pacer::new(0.02);
        p.begin();
        std::thread::sleep(Duration::from_millis(45));
        p.end();
        let r = p.report();
        assert_eq!(
            (r.steps, r.late_steps, r.late_from_work),
            (1, 1, 1),
            "{r:?}"
        );
    }

    #[test]
    fn the_probe_measures_the_stall_time_within_a_span() {
        let probe = StallProbe::start();
        let t0 = Instant::now();
        probe.stalls.lock().unwrap().push((
            t0 + Duration::from_millis(10),
            t0 + Duration::from_millis(40),
        ));
        let ms = Duration::from_millis;
        assert_eq!(probe.stalled_within(t0, t0 + ms(20)), ms(10));
        assert_eq!(probe.stalled_within(t0 + ms(30), t0 + ms(50)), ms(10));
        assert_eq!(probe.stalled_within(t0, t0 + ms(90)), ms(30));
        assert_eq!(probe.stalled_within(t0 + ms(41), t0 + ms(90)), ms(0));
        assert_eq!(probe.stalled_within(t0, t0 + ms(10)), ms(0));
    }
}
