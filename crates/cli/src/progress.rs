//! How the co-simulation's progress, notices and traces reach the terminal: one bar per
//! run (hidden when stderr is not a terminal), notices above the bars, traces on stderr.

use leaseway_cosim::monitor::Monitor;
use std::cell::RefCell;

/// Progress bars on stderr.
pub struct Bars {
    multi: indicatif::MultiProgress,
    bar: RefCell<Option<indicatif::ProgressBar>>,
}

impl Bars {
    pub fn new() -> Bars {
        Bars {
            multi: indicatif::MultiProgress::new(),
            bar: RefCell::new(None),
        }
    }
}

impl Monitor for Bars {
    fn run_started(&self, run: &str, steps: u64) {
        let bar = self.multi.add(indicatif::ProgressBar::new(steps));
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg:>18} [{bar:30}] {percent:>3}% of {len} steps, {elapsed} ({eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_message(run.to_string());
        *self.bar.borrow_mut() = Some(bar);
    }

    fn progress(&self, step: u64) {
        if let Some(b) = self.bar.borrow().as_ref() {
            b.set_position(step);
        }
    }

    fn run_finished(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish();
        }
    }

    fn notice(&self, line: &str) {
        // (Above the bars on a terminal; otherwise, e.g. into a log, as a plain line.)
        if self.multi.is_hidden() {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }

    fn trace(&self, line: &str) {
        self.multi.suspend(|| eprintln!("{line}"));
    }
}

/// The traces `LEASEWAY_TRACE`, `LEASEWAY_TRACE_TABLE` and `LEASEWAY_TRACE_STEPS` ask for.
pub fn trace_from_env() -> leaseway_cosim::monitor::TraceOptions {
    leaseway_cosim::monitor::TraceOptions::from_vars(|k| std::env::var(k).ok())
}
