//! The `leaseway` binary: maps `run()` to an exit code.

// (See Cargo.toml: glibc's allocator was a sixth of a co-simulation step's own time.)
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod bench;
mod benchcosim;
mod benchperception;
mod benchqcar;
mod cli;
mod compare;
mod demand;
mod detect;
mod etcdmetrics;
mod hil;
mod lab;
mod leases;
mod perceive;
mod progress;
mod runcmd;
mod runs;
mod scale;
mod study;
mod sweep;
mod synclatency;

use clap::Parser;

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("LEASEWAY_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(cli::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("leaseway: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn run(cli: cli::Cli) -> anyhow::Result<std::process::ExitCode> {
    match cli.command {
        cli::Command::Run(a) => runcmd::run(a),
        cli::Command::Compare(a) => compare::run(a),
        cli::Command::Study(a) => match a.what {
            Some(cli::StudyKind::Demand(d)) => demand::run(d),
            Some(cli::StudyKind::Scale(s)) => scale::run(s),
            None => study::run(a),
        },
        cli::Command::Sweep(a) => sweep::run(a),
        cli::Command::Leases(a) => leases::run(a),
        cli::Command::Bench(a) => bench::run(a),
        cli::Command::Detect(a) => detect::run(a),
        cli::Command::Perceive(a) => perceive::run(a),
        cli::Command::Agent(a) => hil::agent(a),
        cli::Command::Intersection(a) => lab::intersection(a),
        cli::Command::QcarEmulator(a) => hil::emulator(a),
        cli::Command::Netem(a) => hil::netem(a),
        cli::Command::CarKey(a) => hil::car_key(a),
        cli::Command::EtcdAccess(a) => hil::etcd_access(a),
    }
}
