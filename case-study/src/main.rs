//! The `lanecast-case-study` binary, which `lanecast case-study …` runs:
//! glue only, like `lanecast` itself (same exit codes: 0 ok, 2 bad input
//! or usage, 1 internal failure, 128 + the signal's number when stopped by
//! one).

mod cli;

use clap::Parser;

/// The lane-drop paper's I-81 experiment in Eclipse SUMO: run, plan, collect.
#[derive(Parser, Debug)]
#[command(name = "lanecast case-study", bin_name = "lanecast case-study", version, about, long_about = None)]
struct Args {
    #[command(subcommand)]
    command: cli::CaseStudy,
}

fn main() -> std::process::ExitCode {
    lanecast::cli::exit("lanecast case-study", || {
        let args = match Args::try_parse() {
            Ok(a) => a,
            Err(e) => {
                let code = e.exit_code();
                let _ = e.print();
                // clap uses 0 for --help/--version and 2 for usage errors.
                return if code == 0 {
                    Ok(())
                } else {
                    Err(lanecast::cli::Failure::Usage(anyhow::anyhow!(
                        "see `lanecast case-study --help`"
                    )))
                };
            }
        };
        let _setup = lanecast::cli::setup();
        cli::run(args.command)
    })
}
