//! What a run tells the person running it: progress, notices and, when asked, traces.
//! The binary passes in how (bars, stderr); the co-simulation itself prints nothing.

/// Progress, notices and traces of a run.
pub trait Monitor {
    /// A run begins: its name and how many steps it has at most.
    fn run_started(&self, _run: &str, _steps: u64) {}
    /// `step` of the current run is done.
    fn progress(&self, _step: u64) {}
    /// The current run is over.
    fn run_finished(&self) {}
    /// A line for the person running it (waiting for physical cars, a lost car).
    fn notice(&self, _line: &str) {}
    /// A trace line (only what [`TraceOptions`] asks for).
    fn trace(&self, _line: &str) {}
}

/// Says nothing.
pub struct Silent;

impl Monitor for Silent {}

/// Which traces a run gives its monitor, for debugging a scenario.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TraceOptions {
    /// Every agent's decision, the non-V2V cars and pedestrians near the box, and where
    /// two footprints first touched.
    pub decisions: bool,
    /// With `decisions`: the whole lease table after the first decision at this time, s
    /// (or after this car's).
    pub table_at: Option<(f64, Option<String>)>,
    /// Where the time went in every step whose work took longer than this, ms.
    pub steps_over_ms: Option<f64>,
    /// Each simulated sensor frame: the truth, the tracks and the fused objects.
    pub perception: bool,
}

impl TraceOptions {
    /// From `LEASEWAY_TRACE=1`, `LEASEWAY_TRACE_TABLE=T[@ID]`, `LEASEWAY_TRACE_STEPS=MS` and
    /// `LEASEWAY_TRACE_PERCEPTION=1` as `var` reads them (the binary passes `std::env::var`).
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> TraceOptions {
        let on = |k: &str| var(k).is_some_and(|v| !v.is_empty() && v != "0");
        let decisions = on("LEASEWAY_TRACE");
        let perception = on("LEASEWAY_TRACE_PERCEPTION");
        let table_at = var("LEASEWAY_TRACE_TABLE").and_then(|x| {
            let (at, who) = x.split_once('@').unwrap_or((&x, ""));
            let at = at.parse::<f64>().ok()?;
            Some((at, (!who.is_empty()).then(|| who.to_string())))
        });
        let steps_over_ms = var("LEASEWAY_TRACE_STEPS").and_then(|x| x.parse().ok());
        TraceOptions {
            decisions,
            table_at,
            steps_over_ms,
            perception,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_options_read_the_variables() {
        let vars = |k: &str| match k {
            "LEASEWAY_TRACE" => Some("1".to_string()),
            "LEASEWAY_TRACE_TABLE" => Some("12.5@v2v.s3".to_string()),
            _ => None,
        };
        let o = TraceOptions::from_vars(vars);
        assert!(o.decisions);
        assert_eq!(o.table_at, Some((12.5, Some("v2v.s3".to_string()))));
        assert_eq!(o.steps_over_ms, None);
        assert!(!TraceOptions::from_vars(|_| Some("0".into())).decisions);
    }
}
