//! The `slopedem` binary: a thin command line over the library.
//!
//! - `slopedem run SCENE.json [--out RESULT.json] [--threads N] [--geometry GEOMETRY.json]
//!   [--record x=FILE ...]`
//! - `slopedem serve [--db PATH] [--bind ADDR] [--workers N] ...`
//! - `slopedem bench ...`

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "slopedem",
    version,
    about = "Face-to-face rigid block DEM for rock slopes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene in-process and write the result document.
    Run(RunArgs),
    /// Start the REST service.
    Serve(slopedem::ServeArgs),
    /// Benchmarks.
    Bench(BenchArgs),
}

/// `slopedem bench` arguments.
#[derive(clap::Args)]
struct BenchArgs {
    #[command(subcommand)]
    which: BenchCommand,
}

/// The solver's benchmarks (`slopedem-bench`) and the service's.
#[derive(Subcommand)]
enum BenchCommand {
    #[command(flatten)]
    Solver(slopedem_bench::BenchCommand),
    /// Requests per second of the service's routes and the energy store's write/read time
    /// (issue 3).
    Http(slopedem::bench_http::BenchHttpArgs),
    /// A live server (`--workers 2`) under random valid, invalid, huge and slow requests and
    /// cancels, killed with SIGKILL and restarted every minute; prints status counts, the RSS
    /// curve, /healthz latency, lost or duplicated jobs and `PRAGMA integrity_check` (issue 19).
    Soak(slopedem::bench_soak::BenchSoakArgs),
    /// What `control.history: "all"` costs a job of the jointed slope (wall time and database
    /// bytes per record), against the same job without it (issue 15).
    History(slopedem::bench_history::BenchHistoryArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scene document (JSON).
    scene: std::path::PathBuf,
    /// Write the result here instead of stdout.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Solver threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Also write every block's polyhedron at set-up here (the geometry document, contract
    /// 1.1 §5, as `GET /v1/jobs/{id}/geometry` gives it).
    #[arg(long)]
    geometry: Option<std::path::PathBuf>,
    /// A base-motion component from a text file, `x=FILE`, `y=FILE` or `z=FILE` (repeatable):
    /// one value per line, or `time,accel` CSV. It fills `loads.base_motion.acceleration.x`
    /// (…); the scene's `base_motion.dt` and `scale` apply, and a CSV's times give `dt` when
    /// the scene has none.
    #[arg(long, value_name = "COMPONENT=FILE")]
    record: Vec<String>,
}

/// Writes the geometry document to a file when set-up has assembled the blocks.
struct GeometryWriter {
    path: Option<std::path::PathBuf>,
    error: Option<String>,
}

impl slopedem_solver::analysis::Observer for GeometryWriter {
    fn wants_geometry(&self) -> bool {
        self.path.is_some()
    }

    fn on_geometry(&mut self, geometry: &slopedem_solver::geometry::GeometryDoc) {
        let Some(path) = &self.path else { return };
        let written = std::fs::File::create(path).and_then(|f| {
            use std::io::Write;
            let mut out = std::io::BufWriter::new(f);
            serde_json::to_writer(&mut out, geometry)?;
            out.write_all(b"\n")?;
            out.flush()
        });
        if let Err(e) = written {
            self.error = Some(format!("cannot write {}: {e}", path.display()));
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(args),
        Command::Serve(args) => match slopedem::serve(args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("slopedem serve: {e:#}");
                ExitCode::FAILURE
            }
        },
        Command::Bench(args) => match bench(args.which) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("slopedem bench: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

fn bench(which: BenchCommand) -> anyhow::Result<()> {
    match which {
        BenchCommand::Solver(b) => slopedem_bench::main(&b),
        BenchCommand::Http(h) => slopedem::bench_http::bench_http(h),
        BenchCommand::Soak(s) => slopedem::bench_soak::bench_soak(s),
        BenchCommand::History(h) => slopedem::bench_history::bench_history(h),
    }
}

/// Writes a result document as pretty JSON and a final newline.
fn write_result(
    result: &slopedem_solver::result::ResultDoc,
    out: impl std::io::Write,
) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(out);
    serde_json::to_writer_pretty(&mut out, result)?;
    out.write_all(b"\n")?;
    out.flush()
}

/// The scene text with each `--record COMPONENT=FILE` put into `loads.base_motion` (the
/// scene is then parsed and validated as a whole, so a bad sample is named by its path).
fn with_records(text: String, records: &[String]) -> Result<String, String> {
    if records.is_empty() {
        return Ok(text);
    }
    let mut scene: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("the scene is not JSON: {e}"))?;
    let root = scene
        .as_object_mut()
        .ok_or("the scene is not a JSON object")?;
    let loads = root.entry("loads").or_insert_with(|| serde_json::json!({}));
    let base = loads
        .as_object_mut()
        .ok_or("loads is not an object")?
        .entry("base_motion")
        .or_insert_with(|| serde_json::json!({"acceleration": {}}));
    let base = base
        .as_object_mut()
        .ok_or("loads.base_motion is not an object")?;
    for spec in records {
        let (component, path) = spec
            .split_once('=')
            .filter(|(c, _)| ["x", "y", "z"].contains(c))
            .ok_or_else(|| format!("{spec:?}: give x=FILE, y=FILE or z=FILE"))?;
        let file = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let rec =
            slopedem_solver::loads::parse_record(&file).map_err(|e| format!("{path}: {e}"))?;
        match (rec.dt, base.get("dt").and_then(serde_json::Value::as_f64)) {
            (Some(dt), Some(given)) if (dt - given).abs() > 1e-9 * given => {
                return Err(format!(
                "{path}: its times are {dt} s apart, the scene's loads.base_motion.dt is {given} s"
            ))
            }
            (Some(dt), None) => {
                base.insert("dt".into(), dt.into());
            }
            _ => {}
        }
        let acc = base
            .entry("acceleration")
            .or_insert_with(|| serde_json::json!({}))
            .as_object_mut()
            .ok_or("loads.base_motion.acceleration is not an object")?;
        acc.insert(component.into(), rec.samples.into());
    }
    Ok(scene.to_string())
}

fn run(args: RunArgs) -> ExitCode {
    let text = match std::fs::read_to_string(&args.scene) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("slopedem run: cannot read {}: {e}", args.scene.display());
            return ExitCode::from(2);
        }
    };
    let text = match with_records(text, &args.record) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("slopedem run: --record: {e}");
            return ExitCode::from(2);
        }
    };
    let scene = match slopedem_solver::scene::parse_scene(&text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("slopedem run: scene rejected: {e}");
            return ExitCode::from(2);
        }
    };
    // The document text is not needed once parsed (a million box blocks are ~85 MB of it).
    drop(text);
    // The service's budgets (its default flags), as warnings: the command line runs anyway.
    let limits = slopedem_solver::budget::Limits::default();
    let over = limits
        .check_sizes(&scene)
        .err()
        .map(|e| (e.path, e.message));
    let estimate = slopedem_solver::budget::estimate(&scene);
    for (path, message) in over.into_iter().chain(limits.over(&scene, &estimate)) {
        eprintln!(
            "slopedem run: warning: {path}: {message} (a `slopedem serve` with default flags would reject this scene)"
        );
    }
    let options = slopedem_solver::analysis::RunOptions {
        threads: args.threads,
        max_wall_seconds: None,
        stream_energy: false,
        max_history_records: None,
        interrupt: Default::default(),
    };
    let mut geometry = GeometryWriter {
        path: args.geometry.clone(),
        error: None,
    };
    let result = match slopedem_solver::analysis::run(scene, &options, &mut geometry) {
        Ok(r) => r,
        Err(slopedem_solver::analysis::RunError::Scene(e)) => {
            eprintln!("slopedem run: scene rejected: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("slopedem run: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Some(e) = geometry.error {
        eprintln!("slopedem run: {e}");
        return ExitCode::FAILURE;
    }
    // Streamed to the destination: a million-block result is ~430 MB of text, not held whole.
    let written = match &args.out {
        Some(path) => std::fs::File::create(path).and_then(|f| write_result(&result, f)),
        None => write_result(&result, std::io::stdout().lock()),
    };
    if let Err(e) = written {
        match &args.out {
            Some(path) => eprintln!("slopedem run: cannot write {}: {e}", path.display()),
            None => eprintln!("slopedem run: cannot write the result: {e}"),
        }
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
