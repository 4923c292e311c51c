//! `leaseway agent`, `leaseway qcar-emulator`, `leaseway netem`, `leaseway car-key`.

use crate::cli::{AgentArgs, CarKeyArgs, EmulatorArgs, NetemArgs};
use anyhow::{bail, Context, Result};
use leaseway_core::Turn;
use leaseway_hil::agent::{published_file, run_published, Agent, AgentConfig, Tick};
use leaseway_hil::auth::CarKey;
use leaseway_hil::emulator::{Emulator, EmulatorConfig};
use leaseway_hil::frame::{IntersectionFile, IxScale};
use leaseway_hil::link::{CarLink, HttpCar};
use leaseway_hil::netem::{Impairment, Proxy};
use leaseway_hil::protocol::UdpCar;
use leaseway_store::{shared_runtime, EtcdKv};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn interrupted() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::Relaxed));
    flag
}

pub fn agent(a: AgentArgs) -> Result<std::process::ExitCode> {
    anyhow::ensure!(a.period_ms >= 10, "--period-ms must be at least 10");
    anyhow::ensure!(
        a.v_max.is_none_or(|v| v > 0.0 && v <= 2.0),
        "--v-max must be within (0, 2] m/s"
    );
    anyhow::ensure!(
        a.lost_after > 0.0 && a.stale > 0.0,
        "--lost-after and --stale must be positive"
    );
    let link = car_link(&a)?;
    let etcd = Arc::new(
        EtcdKv::connect_as(shared_runtime()?, &a.etcd, a.auth.access()?)
            .with_context(|| format!("connecting to etcd at {}", a.etcd.join(",")))?,
    );
    let kv: Arc<dyn leaseway_store::Kv> = etcd.clone();
    let file = frame_file(&a, &kv)?;
    let turn = match a.turn.as_str() {
        "left" => Turn::Left,
        "right" => Turn::Right,
        _ => Turn::Straight,
    };
    let range_m = a.range.unwrap_or(if file.intersection == IxScale::City {
        60.0
    } else {
        3.0
    });
    let cfg = AgentConfig {
        id: a.id.clone(),
        prefix: a.prefix.clone(),
        file,
        turn,
        period_s: a.period_ms as f64 / 1e3,
        lost_after_s: a.lost_after,
        max_speed: 2.0,
        stale_s: a.stale,
        depart_at: a.depart_at,
        range_m,
        v_max: a.v_max,
    };
    let mut agent = Agent::new(cfg, link, kv)?;
    if let Some(dir) = &a.frames {
        let root = std::env::current_dir()?;
        let live = leaseway_hil::perceive::LivePerception::start(
            dir,
            &root,
            a.model.as_deref(),
            !a.frames_no_tile,
        )
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("--frames {}", dir.display()))?;
        eprintln!(
            "leaseway agent: perceiving the frames recorded in {}",
            dir.display()
        );
        agent = agent.with_perception(live);
    }
    // Once driving, three periods at most per request (moving to another member within
    // them): while the table is unreachable the car is commanded to stop, period by period.
    etcd.set_retry_budget(Duration::from_millis(3 * a.period_ms));
    run_periods(&a, &mut agent);
    let r = agent.report();
    print_summary(&r);
    if let Some(d) = a.report.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    std::fs::write(&a.report, serde_json::to_string_pretty(&r)?)
        .with_context(|| format!("writing {}", a.report.display()))?;
    println!("report: {}", a.report.display());
    Ok(std::process::ExitCode::SUCCESS)
}

pub fn emulator(a: EmulatorArgs) -> Result<std::process::ExitCode> {
    anyhow::ensure!(
        a.start.len() == 2 && a.start.iter().all(|x| x.is_finite()),
        "--start wants X,Y"
    );
    anyhow::ensure!(a.lane_length > 0.5, "--lane-length must be above 0.5 m");
    let cfg = EmulatorConfig {
        start: [a.start[0], a.start[1]],
        heading_deg: a.heading,
        lane_length_m: a.lane_length,
        watchdog_s: a.watchdog,
        seed: a.seed,
        ..Default::default()
    };
    let mut e = Emulator::start(cfg);
    let h = e
        .serve_http(&a.http)
        .with_context(|| format!("serving HTTP on {}", a.http))?;
    let udp = match &a.car_key {
        Some(file) => {
            let key = key_made_if_absent(file)?;
            let u = e
                .serve_udp(&a.udp, key)
                .with_context(|| format!("serving UDP on {}", a.udp))?;
            format!(
                "on-car protocol v{} on udp://{u} (sealed with {})",
                leaseway_hil::protocol::VERSION,
                file.display()
            )
        }
        None => "no on-car protocol (no --car-key)".to_string(),
    };
    println!(
        "qcar-emulator: HTTP on http://{h}, {udp}; start {:?} heading {} deg",
        a.start, a.heading
    );
    let stop = interrupted();
    let start = Instant::now();
    let mut last = Instant::now();
    while !stop.load(Ordering::Relaxed)
        && !a
            .duration
            .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
    {
        std::thread::sleep(Duration::from_millis(50));
        if last.elapsed() >= Duration::from_secs(1) {
            last = Instant::now();
            let v = e.view();
            println!(
                "t {:6.1} s  at ({:.2}, {:.2}) m  {:.2} m/s  target {:.2}  commands {}{}",
                v.t,
                v.pos[0],
                v.pos[1],
                v.speed,
                v.target,
                v.commands,
                if v.watchdog_tripped {
                    "  WATCHDOG: holding still"
                } else {
                    ""
                }
            );
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `leaseway car-key FILE`.
pub fn car_key(a: CarKeyArgs) -> Result<std::process::ExitCode> {
    anyhow::ensure!(
        a.force || !a.file.exists(),
        "{} exists (--force replaces it; the car's agent must then get the new key)",
        a.file.display()
    );
    write_key(&a.file, &CarKey::generate()?)?;
    println!(
        "wrote a new car key to {} (give it to `leaseway agent --car-key` and, on the car, `hil/qcar_agent.py --key-file`)",
        a.file.display()
    );
    Ok(std::process::ExitCode::SUCCESS)
}

/// `leaseway etcd-access`: the users and roles, each password to its own file.
pub fn etcd_access(a: crate::cli::EtcdAccessArgs) -> Result<std::process::ExitCode> {
    for id in &a.cars {
        anyhow::ensure!(
            !id.is_empty() && !id.contains('/'),
            "--cars: `{id}` cannot name a car (empty, or with a `/`)"
        );
    }
    let access = a.auth.access()?;
    if a.revoke {
        return revoke_access(&a, &access);
    }
    let rt = leaseway_store::shared_runtime()?;
    let mut files = PasswordFiles::in_dir(a.out.clone().context("--out is needed to make users")?);
    let granted =
        leaseway_store::grant::grant(&rt, &a.etcd, &access, &a.prefix, &a.cars, &mut files);
    // A password staged for a user etcd then refused was never set: not left lying about.
    for user in &files.staged {
        let _ = std::fs::remove_file(files.file(user, true));
    }
    let g =
        granted.with_context(|| format!("making the users in the etcd at {}", a.etcd.join(",")))?;
    let prefix = a.prefix.trim_end_matches('/');
    let mut rows = vec![(
        g.intersection.clone(),
        format!("everything under {prefix}/"),
    )];
    for (c, id) in g.cars.iter().zip(&a.cars) {
        rows.push((
            c.clone(),
            format!("{prefix}/car/{id}/ and {prefix}/lease/ (reads {prefix}/)"),
        ));
    }
    if let Some(root) = &g.root {
        rows.push((root.clone(), "everything (authentication turned on)".into()));
    }
    println!("{:<16} {:<56} password file", "user", "may write");
    for (c, may) in &rows {
        let file = files.file(&c.user, false);
        println!("{:<16} {:<56} {}", c.user, may, file.display());
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `etcd-access --revoke`: each car's user and role removed, and its password file where
/// --out names the directory.
fn revoke_access(
    a: &crate::cli::EtcdAccessArgs,
    access: &leaseway_store::Access,
) -> Result<std::process::ExitCode> {
    let rt = leaseway_store::shared_runtime()?;
    let done = leaseway_store::grant::revoke(&rt, &a.etcd, access, &a.cars)
        .with_context(|| format!("removing users in the etcd at {}", a.etcd.join(",")))?;
    println!("{:<16} {:<24} password file", "user", "etcd");
    let files = a.out.clone().map(PasswordFiles::in_dir);
    for (id, r) in a.cars.iter().zip(done) {
        let user = leaseway_store::grant::car_user(id);
        let what = match r {
            leaseway_store::grant::Revoked::Removed => "user and role removed",
            leaseway_store::grant::Revoked::Absent => "had no user",
        };
        let file = match &files {
            Some(files) => {
                let f = files.file(&user, false);
                match std::fs::remove_file(&f) {
                    Ok(()) => format!("{} removed", f.display()),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => "none".to_string(),
                    Err(e) => return Err(e).with_context(|| format!("removing {}", f.display())),
                }
            }
            None => "-".to_string(),
        };
        println!("{user:<16} {what:<24} {file}");
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `DIR/USER.password`, each new one first as `USER.password.new`.
struct PasswordFiles {
    dir: std::path::PathBuf,
    /// The users whose staged password is not kept (yet).
    staged: Vec<String>,
}

impl PasswordFiles {
    /// The password files in `dir`, none staged yet.
    fn in_dir(dir: std::path::PathBuf) -> PasswordFiles {
        PasswordFiles {
            dir,
            staged: Vec::new(),
        }
    }
    fn file(&self, user: &str, staged: bool) -> std::path::PathBuf {
        let new = if staged { ".new" } else { "" };
        self.dir.join(format!("{user}.password{new}"))
    }
}

impl leaseway_store::grant::Passwords for PasswordFiles {
    fn stage(&mut self, c: &leaseway_store::Credentials) -> Result<(), String> {
        self.staged.push(c.user.clone());
        write_secret(&self.file(&c.user, true), &c.password).map_err(|e| format!("{e:#}"))
    }
    fn keep(&mut self, user: &str) -> Result<(), String> {
        self.staged.retain(|u| u != user);
        let (from, to) = (self.file(user, true), self.file(user, false));
        std::fs::rename(&from, &to).map_err(|e| {
            format!(
                "{} -> {}: {e} (the new password is in the first)",
                from.display(),
                to.display()
            )
        })
    }
}

/// A file readable by its owner only, holding `line`.
fn write_secret(file: &std::path::Path, line: &str) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    if let Some(d) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(file)
        .with_context(|| format!("writing {}", file.display()))?;
    // (`mode` applies to a new file only.)
    use std::os::unix::fs::PermissionsExt;
    f.set_permissions(std::fs::Permissions::from_mode(0o600))
        .with_context(|| format!("making {} its owner's only", file.display()))?;
    writeln!(f, "{line}").with_context(|| format!("writing {}", file.display()))
}

/// A key file readable by its owner only.
fn write_key(file: &std::path::Path, key: &CarKey) -> Result<()> {
    write_secret(file, &key.to_hex())
}

/// The key in `file`, made there first if there is none.
fn key_made_if_absent(file: &std::path::Path) -> Result<CarKey> {
    if !file.exists() {
        write_key(file, &CarKey::generate()?)?;
        eprintln!("qcar-emulator: made a new car key in {}", file.display());
    }
    Ok(CarKey::from_file(file)?)
}

pub fn netem(a: NetemArgs) -> Result<std::process::ExitCode> {
    anyhow::ensure!((0.0..1.0).contains(&a.loss), "--loss must be within 0..1");
    anyhow::ensure!(
        a.delay_ms >= 0.0 && a.delay_ms.is_finite(),
        "--delay-ms must not be negative"
    );
    let to: std::net::SocketAddr = std::net::ToSocketAddrs::to_socket_addrs(&a.to)
        .with_context(|| format!("--to {}", a.to))?
        .next()
        .context("--to: no address")?;
    let imp = Impairment {
        delay_s: a.delay_ms / 1e3,
        loss: a.loss,
        seed: a.seed,
    };
    let p = if a.udp {
        Proxy::udp(&a.listen, to, imp)
    } else {
        Proxy::tcp(&a.listen, to, imp)
    }
    .with_context(|| format!("listening on {}", a.listen))?;
    println!(
        "netem: {} {} -> {}, +{} ms, {:.1}% loss",
        if a.udp { "udp" } else { "tcp" },
        p.addr(),
        to,
        a.delay_ms,
        100.0 * a.loss
    );
    let stop = interrupted();
    let start = Instant::now();
    while !stop.load(Ordering::Relaxed)
        && !a
            .duration
            .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    println!(
        "netem: forwarded {}, lost {}",
        p.counters.forwarded.load(Ordering::Relaxed),
        p.counters.lost.load(Ordering::Relaxed)
    );
    Ok(std::process::ExitCode::SUCCESS)
}

/// The link to the car the flags name.
fn car_link(a: &AgentArgs) -> Result<Box<dyn CarLink>> {
    let timeout = Duration::from_millis(a.timeout_ms);
    Ok(match (&a.qcar_http, &a.qcar_udp) {
        (Some(u), None) => {
            let mut c = HttpCar::new(u, timeout)?;
            c.stale_s = a.stale;
            Box::new(c)
        }
        (None, Some(u)) => {
            let file = a.car_key.as_deref().context(
                "--qcar-udp needs --car-key FILE (make one with `leaseway car-key FILE`)",
            )?;
            Box::new(UdpCar::new(u, timeout, CarKey::from_file(file)?)?)
        }
        _ => bail!("give one of --qcar-http and --qcar-udp"),
    })
}

/// The intersection and mat frame: `--intersection`, or the scenario's for this car once
/// its run has published it, or the lab mat.
fn frame_file(a: &AgentArgs, kv: &Arc<dyn leaseway_store::Kv>) -> Result<IntersectionFile> {
    Ok(match &a.intersection {
        Some(p) => IntersectionFile::load(p)?,
        None => {
            // The scenario's frame for this car, once its run is up; the lab mat without one.
            let start = Instant::now();
            let mut said = false;
            loop {
                if let Some(f) = published_file(kv.clone(), &a.prefix, &a.id)? {
                    eprintln!(
                        "agent {}: the mat frame of the scenario ({:?}, scale {})",
                        a.id, f.intersection, f.frame.scale
                    );
                    break f;
                }
                // The run writes frames before its clock: once the clock is there, a second
                // look at the frame is final.
                if run_published(kv.clone(), &a.prefix)
                    || start.elapsed() > Duration::from_secs(a.wait)
                {
                    if let Some(f) = published_file(kv.clone(), &a.prefix, &a.id)? {
                        eprintln!(
                            "agent {}: the mat frame of the scenario ({:?}, scale {})",
                            a.id, f.intersection, f.frame.scale
                        );
                        break f;
                    }
                    eprintln!(
                        "agent {}: no frame published for it under {}: the lab mat (hil/lab.toml)",
                        a.id, a.prefix
                    );
                    break IntersectionFile::default();
                }
                if !std::mem::replace(&mut said, true) {
                    eprintln!(
                        "agent {}: waiting up to {} s for a run under {} to publish its frame",
                        a.id, a.wait, a.prefix
                    );
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    })
}

/// Every period until the run ends, `--duration` or Ctrl-C, saying what it waits for.
fn run_periods(a: &AgentArgs, agent: &mut Agent) {
    let stop = interrupted();
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.println(format!(
        "agent {} on {} joins {} at {}",
        a.id,
        agent.report().link,
        a.prefix,
        a.etcd.join(",")
    ));
    let period = Duration::from_millis(a.period_ms);
    let start = Instant::now();
    let mut k: u32 = 0;
    let mut waiting = Waiting::default();
    loop {
        if stop.load(Ordering::Relaxed)
            || a.duration
                .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        // Once a second: has the run that serves the clock ended?
        if k.is_multiple_of(10) && agent.run_ended() {
            bar.println("the intersection's run has ended");
            break;
        }
        let tick = agent.tick();
        let msg = match &tick {
            Tick::NoClock => format!(
                "waiting for the intersection's clock under {}/clock (nothing serves it: start `leaseway run` with this car, or `leaseway intersection --cars ID`, with this --prefix)",
                a.prefix
            ),
            Tick::Waiting => "waiting for --depart-at".to_string(),
            Tick::StandIn => {
                "back: waiting for the run to hand over its stand-in's blocks".to_string()
            }
            Tick::Fault(e) => format!("car stopped: {e}"),
            Tick::Drove(v, ph) => format!("{ph:?}: {v:.2} m/s"),
            Tick::Done => "crossed, lease released".to_string(),
        };
        if let Some(said) = waiting.say(&tick, &msg) {
            // Said in the log too (the spinner is not drawn without a terminal).
            bar.suspend(|| eprintln!("agent {}: {said}", a.id));
        }
        bar.set_message(msg);
        bar.tick();
        k += 1;
        let due = start + period * k;
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    bar.finish_and_clear();
}

/// What the agent is waiting for, said at once and every 5 s while it lasts.
#[derive(Default)]
struct Waiting {
    what: Option<(String, Instant)>,
    last_said: Option<Instant>,
}

impl Waiting {
    /// The line to say now, if any.
    fn say(&mut self, tick: &Tick, msg: &str) -> Option<String> {
        if !matches!(tick, Tick::NoClock | Tick::Waiting | Tick::StandIn) {
            self.what = None;
            return None;
        }
        let now = Instant::now();
        let since = match &self.what {
            Some((m, since)) if m == msg => *since,
            _ => {
                self.what = Some((msg.to_string(), now));
                self.last_said = None;
                now
            }
        };
        if self
            .last_said
            .is_some_and(|t| now - t < Duration::from_secs(5))
        {
            return None;
        }
        self.last_said = Some(now);
        let for_s = (now - since).as_secs();
        Some(if for_s == 0 {
            msg.to_string()
        } else {
            format!("{msg} ({for_s} s)")
        })
    }
}

/// The agent's summary table.
fn print_summary(r: &leaseway_hil::agent::AgentReport) {
    println!("\nagent {} ({})", r.id, r.link);
    println!(
        "  periods {}, lost {:.1} s (then held {} periods for the hand-over), released after crossing: {}",
        r.periods, r.lost_s, r.stand_in_periods, r.released
    );
    println!(
        "  loop (car -> etcd -> lease -> command) p50 {:.1} ms, p99 {:.1} ms; clock error bound {}",
        r.loop_ms_p50,
        r.loop_ms_p99,
        r.clock_error_ms
            .map_or("-".into(), |x| format!("{x:.2} ms"))
    );
    println!(
        "  bandwidth: etcd {:.0} B/s, car {:.0} B/s",
        r.etcd_bytes_per_s, r.car_bytes_per_s
    );
    if let Some(p) = &r.perception {
        println!(
            "  perception: {} frames offered, {} perceived, {} dropped while the detector was busy, {} skipped (bad input), {} superseded before it polled; tracks in {} periods (at most {})",
            p.detector.offered, p.detector.perceived, p.detector.dropped, p.detector.failed, p.superseded, p.periods_with_tracks, p.max_tracks
        );
    }
    if !r.faults.is_empty() {
        println!(
            "  faults: {}",
            r.faults
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}
