//! slopedem-bench: the solver's benchmarks and report writers (`slopedem bench grid | slope |
//! accuracy | stability`), printing machine-readable JSON lines with the core count. The
//! service's own benchmark (`slopedem bench http`) lives in the root package.

#![warn(missing_docs)]

pub mod accuracy;
pub mod deformable;
pub mod floor;
pub mod grid;
pub mod harness;
pub mod slope;
pub mod stability;
pub mod verdicts;

/// The benchmarks.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum BenchCommand {
    /// Grid of unit cubes on a fixed base (contract section 3).
    Grid(GridArgs),
    /// Generation and set-up of a jointed slope of about N blocks (issue 6).
    Slope(SlopeArgs),
    /// Error against run time on scenes with exact answers (issue 4): writes
    /// docs/accuracy.md and docs/accuracy.svg.
    Accuracy(AccuracyArgs),
    /// Stiff and extreme scenes, measured stability limit (issue 4): writes docs/stability.md.
    Stability(StabilityArgs),
    /// Deformable blocks (issue 18): the checks of docs/deformable.md; writes
    /// docs/deformable-wave.svg and the generated tables of docs/deformable.md and
    /// docs/stability.md.
    Deformable(DeformableArgs),
}

/// `slopedem bench deformable` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct DeformableArgs {
    /// Directory of deformable.md, stability.md and deformable-wave.svg.
    #[arg(long, default_value = "docs")]
    pub out_dir: std::path::PathBuf,
}

/// `slopedem bench slope` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct SlopeArgs {
    /// Target number of blocks (the joint spacing is chosen to give about this many).
    #[arg(long, default_value_t = 10_000)]
    pub blocks: usize,
    /// Threads (default all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also time the kinematic and limit-equilibrium check (it generates the slope again).
    #[arg(long)]
    pub kinematics: bool,
    /// Also time this many steps of the slope from its equilibrium start (it generates the
    /// slope again) and report `steps`: ns per LP-step, its floor and the state hash.
    #[arg(long)]
    pub steps: Option<u64>,
}

/// `slopedem bench accuracy` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct AccuracyArgs {
    /// Directory for accuracy.md and accuracy.svg.
    #[arg(long, default_value = "docs")]
    pub out_dir: std::path::PathBuf,
    /// The reduced sweep of the test suite (three time steps, lp_refine 0..2, short runs).
    #[arg(long)]
    pub quick: bool,
}

/// `slopedem bench stability` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct StabilityArgs {
    /// Directory for stability.md.
    #[arg(long, default_value = "docs")]
    pub out_dir: std::path::PathBuf,
    /// A reduced run (few steps, no bisection).
    #[arg(long)]
    pub quick: bool,
    /// Run only the verdict sweep (issue 12) and write it to `<out-dir>/stability-verdicts.md`.
    #[arg(long)]
    pub verdicts: bool,
    /// With `--verdicts`: only these cases (comma-separated; default all).
    #[arg(long, value_delimiter = ',')]
    pub cases: Vec<String>,
    /// With `--verdicts`: only these kn values (comma-separated; default 1e6..1e15).
    #[arg(long, value_delimiter = ',')]
    pub kn: Vec<f64>,
    /// With `--verdicts`: only these block sizes, m (comma-separated; default 0.1,1,10,100).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<f64>,
    /// With `--verdicts`: run nothing, write the report from the JSON lines of earlier runs
    /// (a later line for the same case, kn and size replaces an earlier one).
    #[arg(long)]
    pub from_jsonl: Vec<std::path::PathBuf>,
}

/// `slopedem bench grid` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct GridArgs {
    /// Blocks along x.
    #[arg(long)]
    pub nx: usize,
    /// Blocks along y.
    #[arg(long)]
    pub ny: usize,
    /// Blocks along z.
    #[arg(long)]
    pub nz: usize,
    /// Steps to time.
    #[arg(long)]
    pub steps: u64,
    /// Threads (default all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Force every optional term into the step loop, to measure what the plan saves.
    #[arg(long)]
    pub full_plan: bool,
    /// Start from the static equilibrium (`control.initial: "equilibrium"`) and report the
    /// solve (`initial`: method, seconds, residual, ...); default: at rest, as in version 1.
    #[arg(long)]
    pub equilibrium: bool,
    /// Put every contact face under water (`loads.water` with a level above the grid), to
    /// measure what the water pass costs.
    #[arg(long)]
    pub water: bool,
}

/// Runs a benchmark subcommand.
pub fn main(which: &BenchCommand) -> anyhow::Result<()> {
    match which {
        BenchCommand::Grid(g) => grid::bench_grid(g),
        BenchCommand::Slope(s) => slope::bench_slope(s),
        BenchCommand::Accuracy(a) => accuracy::bench_accuracy(a),
        BenchCommand::Stability(a) => stability::bench_stability(a),
        BenchCommand::Deformable(a) => deformable::bench_deformable(&a.out_dir),
    }
}

pub use slopedem_solver::memory::{peak_rss_bytes, rss_bytes};
