//! The `lanecast-case-study` binary, which `lanecast case-study …` runs:
//! glue only, like `lanecast` itself (same exit codes: 0 ok, 2 bad input
//! or usage, 1 internal failure, 128 + the signal's number when stopped by
//! one).

mod cli;

/// The lane-drop paper's I-81 experiment in Eclipse SUMO: run, plan, collect.
#[derive(clap::Parser, Debug)]
#[command(name = "lanecast case-study", bin_name = "lanecast case-study", version, about, long_about = None)]
struct Args {
    #[command(subcommand)]
    command: cli::CaseStudy,
}

fn main() -> std::process::ExitCode {
    lanecast::cli::exit("lanecast case-study", || {
        let Some(args) = lanecast::cli::parse::<Args>("lanecast case-study")? else {
            return Ok(());
        };
        let _setup = lanecast::cli::setup();
        cli::run(args.command)
    })
}
