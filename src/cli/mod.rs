//! The `lanecast` command line (feature `cli`): parsing (clap), dispatch
//! to the subcommands, and the pieces every lanecast binary shares.
//!
//! The `lanecast` binary is [`main`] and nothing else. `lanecast case-study`
//! is dispatched to the separate `lanecast-case-study` binary (the
//! workspace member `case-study/`) the way git and cargo run external
//! subcommands ([`external`]); that binary uses the shared pieces here:
//! parsing and exit codes ([`parse`], [`Failure`], [`exit`]), text readers ([`read_text`],
//! [`parse_file`]), stdout ([`out`]), table loading under the shard rule
//! ([`load_table`]), stop signals ([`Stop`]) and plot writing
//! ([`write_plot`]).
//!
//! Subcommands, one module each: `generate`, `inspect`, `lookup`,
//! `prob` (`prob` and `curve`), `advise` (`advise` and `fit-traffic`),
//! `shards` (`merge` and `plan`), `bench`, `export`; `backend` picks the
//! CPU or GPU for `generate` and `bench`.

mod advise;
pub mod backend;
mod bench;
mod export;
pub mod external;
mod generate;
mod inspect;
mod lookup;
mod plot;
mod prob;
mod shards;
mod signals;

pub use generate::resolve_grid;
pub use plot::{register_fonts, write_plot};
pub use prob::{DEFAULT_TABLE, load_table, require_complete};
pub use signals::Stop;

use clap::Subcommand;
use std::fmt;

/// Lane-change success probabilities from a Monte Carlo table.
#[derive(clap::Parser, Debug)]
#[command(name = "lanecast", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate a normalised two-lane table by Monte Carlo.
    Generate(generate::Args),
    /// Show a table's header and provenance, and check its contents.
    Inspect(inspect::Args),
    /// Interpolate a probability in a table.
    Lookup(lookup::Args),
    /// Probability of reaching a lane within a distance, from physical inputs.
    Prob(prob::ProbArgs),
    /// Probability curves over distance for every number of lanes (CSV or plot).
    Curve(prob::CurveArgs),
    /// Advise a vehicle on a lane that ends: change lanes now or not.
    Advise(advise::AdviseArgs),
    /// Fit traffic parameters (speed, time-headway lognormal) from detector records.
    FitTraffic(advise::FitArgs),
    /// Add up partial tables (shards over path ranges) exactly.
    Merge(shards::MergeArgs),
    /// Print one `generate` command per shard, for a cluster or GNU parallel.
    Plan(shards::PlanArgs),
    /// Time the same workload on the CPU and the GPU and check they agree.
    Bench(bench::BenchArgs),
    /// Cut, resample and quantise a table for a device (artifact, C or Rust).
    Export(export::ExportArgs),
    /// The lane-drop paper's I-81 experiment in SUMO: run, plan, collect
    /// (runs the `lanecast-case-study` binary; see `lanecast case-study --help`).
    #[command(name = "case-study", disable_help_flag = true)]
    CaseStudy(external::Args),
}

/// Why a command failed; decides the exit code.
#[derive(Debug)]
pub enum Failure {
    /// Bad input or usage (exit 2).
    Usage(anyhow::Error),
    /// Something failed that should not (exit 1).
    Internal(anyhow::Error),
    /// Stopped by Ctrl-C, SIGTERM or SIGHUP (exit 128 + the signal's
    /// number: 130, 143, 129).
    Interrupted {
        /// What happened, what was kept and what to do next.
        message: String,
        /// The exit code.
        code: u8,
    },
    /// stdout was closed early (exit 0, nothing printed).
    BrokenPipe,
    /// An external subcommand's binary failed with this exit code and
    /// said why itself (nothing more printed).
    External {
        /// Its exit code.
        code: u8,
    },
}

impl Failure {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Internal(_) => 1,
            Failure::Interrupted { code, .. } => *code,
            Failure::BrokenPipe => 0,
            Failure::External { code } => *code,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Usage(e) | Failure::Internal(e) => write!(f, "{e:#}"),
            Failure::Interrupted { message, .. } => write!(f, "{message}"),
            Failure::BrokenPipe | Failure::External { .. } => Ok(()),
        }
    }
}

/// Marks an error as the user's (exit 2).
pub trait UsageContext<T> {
    /// Converts the error into [`Failure::Usage`].
    fn usage(self) -> Result<T, Failure>;
}

impl<T, E: Into<anyhow::Error>> UsageContext<T> for Result<T, E> {
    fn usage(self) -> Result<T, Failure> {
        self.map_err(|e| Failure::Usage(e.into()))
    }
}

/// Marks an error as internal (exit 1).
pub trait InternalContext<T> {
    /// Converts the error into [`Failure::Internal`].
    fn internal(self) -> Result<T, Failure>;
}

impl<T, E: Into<anyhow::Error>> InternalContext<T> for Result<T, E> {
    fn internal(self) -> Result<T, Failure> {
        self.map_err(|e| Failure::Internal(e.into()))
    }
}

/// The payload encoding named on the command line.
pub fn parse_encoding(name: &str) -> anyhow::Result<crate::format::Encoding> {
    crate::format::Encoding::from_name(name).ok_or_else(|| {
        anyhow::anyhow!("unknown encoding `{name}`: use unorm16, unorm8, f16, f32 or counts")
    })
}

/// The largest text input (CSV, JSON, grid spec) a command reads: inputs
/// are read whole, so a device or pipe that never ends (`/dev/zero`) must
/// stop somewhere. 2 GiB is about 100 million detector records.
pub const MAX_TEXT_INPUT: u64 = 2 << 30;

/// Reads a text input whole (`-` is stdin), refusing one over
/// [`MAX_TEXT_INPUT`] and text that is not UTF-8, naming it in the error.
pub fn read_text(path: &std::path::Path) -> anyhow::Result<String> {
    use std::io::Read;
    let name = if path.as_os_str() == "-" {
        "stdin".to_string()
    } else {
        path.display().to_string()
    };
    let failed =
        |e: std::io::Error| anyhow::anyhow!("cannot read {name}: {e}", e = crate::error::Chain(&e));
    let mut bytes = Vec::new();
    if path.as_os_str() == "-" {
        std::io::stdin()
            .lock()
            .take(MAX_TEXT_INPUT + 1)
            .read_to_end(&mut bytes)
    } else {
        std::fs::File::open(path).and_then(|f| f.take(MAX_TEXT_INPUT + 1).read_to_end(&mut bytes))
    }
    .map_err(failed)?;
    if bytes.len() as u64 > MAX_TEXT_INPUT {
        anyhow::bail!(
            "{name} holds more than {} GiB of text, the most lanecast reads at once (it reads inputs whole); split it, e.g. by detector or by day",
            MAX_TEXT_INPUT >> 30
        );
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "cannot read {name}: not UTF-8 text (the first bad byte is at offset {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// Reads `path` and parses its text, naming the file in any error.
pub fn parse_file<T, E: std::error::Error + Send + Sync + 'static>(
    path: &std::path::Path,
    parse: impl FnOnce(&str) -> Result<T, E>,
) -> anyhow::Result<T> {
    let text = read_text(path)?;
    parse(&text).map_err(|e| anyhow::Error::new(e).context(path.display().to_string()))
}

/// The error of a failed write: "cannot write PATH: " and the whole chain
/// of causes, each once (the output error names the file itself).
pub fn cannot_write(e: crate::output::OutputError) -> anyhow::Error {
    anyhow::anyhow!("{}", crate::error::Chain(&e))
}

/// Checks, before any work, that `path` can receive an output file (`what`
/// names it in the message): not a directory, in a folder that exists.
pub fn check_output_path(
    path: &std::path::Path,
    what: &str,
    inputs: &[&std::path::Path],
) -> anyhow::Result<()> {
    crate::output::Output::prepare(path, inputs)
        .map(|_| ())
        .map_err(|e| anyhow::anyhow!("{what}: {e}", e = crate::error::Chain(&e)))
}

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid" on every device
/// open when the variable is unset or names no folder (as in containers and
/// CI). Point it at a private folder for the run then, so a run that
/// succeeds is quiet; the folder goes when the returned guard drops.
fn quiet_mesa() -> Option<std::path::PathBuf> {
    let valid =
        std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if valid {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("lanecast-runtime-{}", std::process::id()));
    #[cfg(unix)]
    let made = {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new().mode(0o700).create(&dir).is_ok()
    };
    #[cfg(not(unix))]
    let made = std::fs::create_dir(&dir).is_ok();
    if !made {
        return None;
    }
    // SAFETY: called first thing in `run`, before any thread starts.
    unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    Some(dir)
}

/// The folder made by [`quiet_mesa`], if any, removed on drop.
struct RuntimeDir(Option<std::path::PathBuf>);

impl Drop for RuntimeDir {
    fn drop(&mut self) {
        if let Some(d) = &self.0 {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// Writes to stdout, turning a closed pipe into [`Failure::BrokenPipe`].
pub fn out(text: &str) -> Result<(), Failure> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(Failure::BrokenPipe),
        Err(e) => Err(Failure::Internal(e.into())),
    }
}

/// Runs `run` (one of lanecast's binaries, `name` in messages), prints its
/// failure as "NAME: message" and returns the exit code: 0 ok (also when
/// stdout was closed early), 2 bad input or usage, 1 internal failure,
/// 128 + the signal's number when stopped by one.
pub fn exit(name: &str, run: impl FnOnce() -> Result<(), Failure>) -> std::process::ExitCode {
    match run() {
        Ok(()) | Err(Failure::BrokenPipe) => std::process::ExitCode::SUCCESS,
        Err(Failure::External { code }) => std::process::ExitCode::from(code),
        Err(f) => {
            // Not eprintln!: it panics when stderr cannot be written
            // (`2>/dev/full`), and the exit code must still say what failed.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "{name}: {f}");
            std::process::ExitCode::from(f.exit_code())
        }
    }
}

/// The `lanecast` binary: parses the command line, runs the subcommand and
/// returns the exit code ([`exit`]).
pub fn main() -> std::process::ExitCode {
    exit("lanecast", run)
}

/// Sets up logging, and Mesa's runtime folder where it is missing, for
/// the length of a command: call first thing in a binary's `run`, before
/// any thread starts; keep the guard until the command is done.
pub fn setup() -> impl Drop {
    let runtime_dir = quiet_mesa();
    // RUST_LOG=warn (or info, debug) shows the library's and wgpu's log;
    // by default only errors, so that a run that succeeds stays quiet.
    let _ = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("error"))
        .format_timestamp(None)
        .try_init();
    RuntimeDir(runtime_dir)
}

/// Parses the command line of the binary `name` into `P`. `Ok(None)`: clap
/// printed the help or the version (exit 0). A usage error is printed by
/// clap and becomes [`Failure::Usage`], pointing at `NAME --help`.
pub fn parse<P: clap::Parser>(name: &str) -> Result<Option<P>, Failure> {
    match P::try_parse() {
        Ok(p) => Ok(Some(p)),
        Err(e) => {
            let code = e.exit_code();
            let _ = e.print();
            // clap uses 0 for --help/--version and 2 for usage errors.
            if code == 0 {
                Ok(None)
            } else {
                Err(Failure::Usage(anyhow::anyhow!("see `{name} --help`")))
            }
        }
    }
}

/// Parses the command line and runs the subcommand.
fn run() -> Result<(), Failure> {
    let Some(cli) = parse::<Cli>("lanecast")? else {
        return Ok(());
    };
    // An external subcommand's binary sets up its own run.
    let _setup = (!matches!(cli.command, Command::CaseStudy(_))).then(setup);
    match cli.command {
        Command::CaseStudy(a) => external::run("case-study", a),
        Command::Generate(a) => generate::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Lookup(a) => lookup::run(a),
        Command::Prob(a) => prob::run_prob(a),
        Command::Curve(a) => prob::run_curve(a),
        Command::Merge(a) => shards::run_merge(a),
        Command::Advise(a) => advise::run_advise(a),
        Command::FitTraffic(a) => advise::run_fit(a),
        Command::Plan(a) => shards::run_plan(a),
        Command::Bench(a) => bench::run(a),
        Command::Export(a) => export::run(a),
    }
}
