//! The PostgreSQL server the service tests run against.
//!
//! `SLOPEDEM_TEST_PG_URL` (a superuser URL of a throwaway cluster; `.ci/run` starts one and
//! sets it) is used when set. Otherwise the first PostgreSQL test starts a private cluster for
//! this test process: `initdb` and `pg_ctl` from `/usr/lib/postgresql/*/bin` (or `PATH`), in a
//! temporary directory, on a free 127.0.0.1 port, as the `postgres` user when running as root
//! (initdb refuses root); it is stopped and removed when the test process exits. Either way
//! each test gets a fresh database of its own. When PostgreSQL is missing or does not start,
//! the PostgreSQL tests fail (they never skip).

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The superuser URL of the test cluster (starting the private cluster on first use).
pub fn admin_url() -> &'static str {
    static URL: OnceLock<String> = OnceLock::new();
    URL.get_or_init(|| match std::env::var("SLOPEDEM_TEST_PG_URL") {
        Ok(url) if !url.is_empty() => url,
        _ => start_private_cluster().unwrap_or_else(|e| {
            panic!(
                "PostgreSQL tests need a server: set SLOPEDEM_TEST_PG_URL, or install PostgreSQL \
                 (Debian: apt-get install postgresql) so the tests can start their own: {e}"
            )
        }),
    })
}

/// `url` with its database name replaced by `db`.
pub fn with_database(url: &str, db: &str) -> String {
    let (base, query) = match url.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (url, None),
    };
    let scheme_end = base.find("://").map_or(0, |i| i + 3);
    let host_part = match base[scheme_end..].find('/') {
        Some(i) => &base[..scheme_end + i],
        None => base,
    };
    match query {
        Some(q) => format!("{host_part}/{db}?{q}"),
        None => format!("{host_part}/{db}"),
    }
}

/// Runs one statement on the admin database, on a runtime of its own (callers may be inside
/// a tokio runtime, or in a destructor).
pub fn admin_execute(sql: String) -> Result<(), String> {
    let url = admin_url().to_string();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| e.to_string())?;
        rt.block_on(async {
            use sqlx::Connection as _;
            let mut conn = sqlx::PgConnection::connect(&url)
                .await
                .map_err(|e| format!("connecting to {url}: {e}"))?;
            sqlx::raw_sql(sqlx::AssertSqlSafe(sql.clone()))
                .execute(&mut conn)
                .await
                .map_err(|e| format!("{sql}: {e}"))?;
            conn.close().await.map_err(|e| e.to_string())
        })
    })
    .join()
    .map_err(|_| "admin thread panicked".to_string())?
}

/// A fresh database for one test, dropped with it.
pub struct PgDatabase {
    pub name: String,
    pub url: String,
}

impl PgDatabase {
    pub fn create() -> PgDatabase {
        let name = format!("slopedem_t_{}", uuid::Uuid::now_v7().simple());
        admin_execute(format!("CREATE DATABASE {name}"))
            .unwrap_or_else(|e| panic!("creating the test database: {e}"));
        let url = with_database(admin_url(), &name);
        PgDatabase { name, url }
    }
}

impl Drop for PgDatabase {
    fn drop(&mut self) {
        // Best effort: a failure here must not hide the test's own outcome.
        let _ = admin_execute(format!(
            "DROP DATABASE IF EXISTS {} WITH (FORCE)",
            self.name
        ));
    }
}

/// The directory with initdb and pg_ctl: the newest /usr/lib/postgresql/N/bin, else PATH.
fn bin_dir() -> Option<PathBuf> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let v = e.file_name().to_str()?.parse::<u32>().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").is_file().then_some((v, bin))
        })
        .collect();
    found.sort();
    found.pop().map(|(_, b)| b)
}

/// A command run as the `postgres` user when we are root (initdb and postgres refuse root).
fn pg_command(program: &Path, as_postgres: bool) -> Command {
    if as_postgres {
        let mut c = Command::new("runuser");
        c.args(["-u", "postgres", "--"]).arg(program);
        c
    } else {
        Command::new(program)
    }
}

fn run(mut c: Command, what: &str) -> Result<(), String> {
    let out = c.output().map_err(|e| format!("{what}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{what} failed ({}): {}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

/// What the exit handler stops and removes.
static CLUSTER: OnceLock<(PathBuf, PathBuf, bool)> = OnceLock::new();

extern "C" fn stop_private_cluster() {
    if let Some((pg_ctl, dir, as_postgres)) = CLUSTER.get() {
        let mut c = pg_command(pg_ctl, *as_postgres);
        c.arg("-D")
            .arg(dir.join("data"))
            .args(["-m", "immediate", "-w", "stop"]);
        let _ = c.output();
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn start_private_cluster() -> Result<String, String> {
    let bin = bin_dir()
        .or_else(|| {
            let out = Command::new("pg_config").arg("--bindir").output().ok()?;
            let p = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
            p.join("initdb").is_file().then_some(p)
        })
        .ok_or("no initdb under /usr/lib/postgresql/*/bin or pg_config --bindir")?;
    // SAFETY: geteuid has no preconditions and cannot fail.
    let as_postgres = unsafe { libc::geteuid() } == 0;
    let dir = std::env::temp_dir().join(format!("slopedem-test-pg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    if as_postgres {
        run(
            {
                let mut c = Command::new("chown");
                c.arg("postgres:").arg(&dir);
                c
            },
            "chown of the cluster directory to postgres",
        )?;
    }
    let data = dir.join("data");
    let mut initdb = pg_command(&bin.join("initdb"), as_postgres);
    initdb
        .arg("-D")
        .arg(&data)
        .args(["-U", "postgres", "--auth=trust", "-E", "UTF8", "--no-sync"]);
    run(initdb, "initdb")?;
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("finding a free port: {e}"))?
        .port();
    let pg_ctl = bin.join("pg_ctl");
    let mut start = pg_command(&pg_ctl, as_postgres);
    start
        .arg("-D")
        .arg(&data)
        .arg("-l")
        .arg(dir.join("server.log"))
        .arg("-o")
        .arg(format!(
            "-p {port} -c listen_addresses=127.0.0.1 -k {} -c fsync=off -c max_connections=300",
            dir.display()
        ))
        .args(["-w", "-t", "60", "start"]);
    let started = run(start, "pg_ctl start");
    // Registered even if the start failed half way, so nothing is left running.
    let _ = CLUSTER.set((pg_ctl, dir.clone(), as_postgres));
    // SAFETY: registers a plain extern "C" function with no arguments to run at exit.
    unsafe { libc::atexit(stop_private_cluster) };
    started.map_err(|e| {
        let log = std::fs::read_to_string(dir.join("server.log")).unwrap_or_default();
        format!("{e}\nserver log:\n{log}")
    })?;
    Ok(format!("postgres://postgres@127.0.0.1:{port}/postgres"))
}
