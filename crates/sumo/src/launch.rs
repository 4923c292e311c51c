//! Finding SUMO in the project's virtualenv and building its command line. Both
//! backends start SUMO from the same [`SumoLaunch`], so a scenario runs with exactly the
//! same options over libsumo and TraCI.

use crate::backend::SumoError;
use crate::traci::TraciBackend;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Everything SUMO is started with.
#[derive(Clone, Debug)]
pub struct SumoLaunch {
    /// The `.net.xml`.
    pub net: PathBuf,
    /// Route files (vTypes, vehicles, persons).
    pub routes: Vec<PathBuf>,
    /// Step length, seconds.
    pub step_s: f64,
    /// SUMO's random seed.
    pub seed: u64,
    /// End of the simulation, seconds.
    pub end_s: f64,
    /// Directory for `tripinfo.xml` and `collisions.xml`.
    pub out_dir: PathBuf,
}

impl SumoLaunch {
    /// SUMO's options (without the binary).
    pub fn args(&self) -> Vec<String> {
        let p = |x: &Path| x.display().to_string();
        let routes = self
            .routes
            .iter()
            .map(|r| p(r))
            .collect::<Vec<_>>()
            .join(",");
        let mut a: Vec<String> = vec![
            "--net-file".into(),
            p(&self.net),
            "--route-files".into(),
            routes,
            "--step-length".into(),
            format!("{}", self.step_s),
            "--seed".into(),
            self.seed.to_string(),
            "--begin".into(),
            "0".into(),
            "--end".into(),
            format!("{}", self.end_s),
            "--tripinfo-output".into(),
            p(&self.out_dir.join("tripinfo.xml")),
            // Every vehicle the demand generated gets a trip, arrived or not: a junction
            // that leaves part of its demand queued is not credited with the delay of the
            // vehicles it let through only.
            "--tripinfo-output.write-unfinished".into(),
            "true".into(),
            "--tripinfo-output.write-undeparted".into(),
            "true".into(),
            // Fuel per trip (SUMO's default HBEFA class for passenger cars).
            "--device.emissions.probability".into(),
            "1".into(),
            "--collision-output".into(),
            p(&self.out_dir.join("collisions.xml")),
            // Count collisions, keep the vehicles (a removed vehicle would hide a second one).
            "--collision.action".into(),
            "warn".into(),
            "--collision.check-junctions".into(),
            "true".into(),
            "--collision.mingap-factor".into(),
            "0".into(),
            // A stuck car is a finding, not something to teleport away.
            "--time-to-teleport".into(),
            "-1".into(),
            "--no-step-log".into(),
            "true".into(),
            "--no-warnings".into(),
            "true".into(),
            "--duration-log.disable".into(),
            "true".into(),
        ];
        a.retain(|s| !s.is_empty());
        a
    }

    /// Checks the input files exist, naming the one that does not.
    pub fn check_files(&self) -> Result<(), SumoError> {
        for f in std::iter::once(&self.net).chain(self.routes.iter()) {
            if !f.is_file() {
                return Err(SumoError::Start(format!("{} does not exist", f.display())));
            }
        }
        std::fs::create_dir_all(&self.out_dir)
            .map_err(|e| SumoError::Start(format!("creating {}: {e}", self.out_dir.display())))
    }

    /// Starts `sumo` from `sumo_home` listening for TraCI on a free loopback port and
    /// connects to it.
    pub fn start_traci(&self, sumo_home: &Path) -> Result<TraciBackend, SumoError> {
        self.check_files()?;
        let bin = sumo_home.join("bin").join("sumo");
        if !bin.is_file() {
            return Err(SumoError::Start(format!(
                "{} not found (SUMO_HOME {})",
                bin.display(),
                sumo_home.display()
            )));
        }
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| SumoError::Start(format!("no free port: {e}")))?
            .port();
        let log = self.out_dir.join("sumo.log");
        let logf = std::fs::File::create(&log)
            .map_err(|e| SumoError::Start(format!("creating {}: {e}", log.display())))?;
        let child = Command::new(&bin)
            .args(self.args())
            .args(["--remote-port", &port.to_string(), "--num-clients", "1"])
            .env("SUMO_HOME", sumo_home)
            .stdin(Stdio::null())
            .stdout(
                logf.try_clone()
                    .map_err(|e| SumoError::Start(e.to_string()))?,
            )
            .stderr(logf)
            .spawn()
            .map_err(|e| SumoError::Start(format!("{}: {e}", bin.display())))?;
        TraciBackend::connect(
            &format!("127.0.0.1:{port}"),
            Some(child),
            Duration::from_secs(20),
        )
        .map_err(|e| match e {
            SumoError::Start(m) => SumoError::Start(format!("{m}; see {}", log.display())),
            other => other,
        })
    }
}

/// SUMO_HOME: `$SUMO_HOME` if set, else asked from the project virtualenv's `sumo`
/// package (`$LEASEWAY_VENV`, or `.venv` in the current directory or above it).
pub fn find_sumo_home() -> Result<PathBuf, SumoError> {
    if let Some(h) = std::env::var_os("SUMO_HOME") {
        let h = PathBuf::from(h);
        if h.join("bin").join("sumo").is_file() {
            return Ok(h);
        }
    }
    let python = find_venv()?.join("bin").join("python");
    let out = Command::new(&python)
        .args(["-c", "import sumo; print(sumo.SUMO_HOME)"])
        .output()
        .map_err(|e| SumoError::Start(format!("{}: {e}", python.display())))?;
    if !out.status.success() {
        return Err(SumoError::Start(format!(
            "the virtualenv has no SUMO ({}): run scripts/setup.sh",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}

/// The project virtualenv.
pub fn find_venv() -> Result<PathBuf, SumoError> {
    if let Some(v) = std::env::var_os("LEASEWAY_VENV") {
        return Ok(PathBuf::from(v));
    }
    let mut dir = std::env::current_dir().map_err(|e| SumoError::Start(e.to_string()))?;
    loop {
        let v = dir.join(".venv");
        if v.join("bin").join("python").exists() {
            return Ok(v);
        }
        if !dir.pop() {
            return Err(SumoError::Start(
                "no .venv here or above (set LEASEWAY_VENV, or run scripts/setup.sh)".into(),
            ));
        }
    }
}
