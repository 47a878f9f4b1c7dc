//! `slopedem bench ...` subcommands: machine-readable JSON lines, with the core count.

/// `slopedem bench` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub which: BenchCommand,
}

/// The benchmarks.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum BenchCommand {
    /// Grid of unit cubes on a fixed base (contract section 3).
    Grid(GridArgs),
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
}

/// Runs a benchmark subcommand.
pub fn main(args: BenchArgs) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("not built yet")
}
