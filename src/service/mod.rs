//! The REST service (axum + SQLite): routes, store, workers. See contract sections 3 and 4.

/// Flags of `slopedem serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// SQLite database file (default ./slopedem-data/slopedem.db).
    #[arg(long)]
    pub db: Option<std::path::PathBuf>,
    /// Address to bind.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: String,
    /// Jobs run at a time.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
}

/// Runs the service until SIGTERM / Ctrl-C.
pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("not built yet")
}
