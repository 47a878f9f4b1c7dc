//! Test harness: a real server on 127.0.0.1:0 with a temporary database (a SQLite file or a
//! fresh PostgreSQL database, see [`TestDb`] and [`both_stores!`]), each on its own tokio
//! runtime in its own thread (so a "crash" can drop every task at once, as kill -9 would), and
//! an HTTP client that checks every JSON response against openapi.yaml.

use serde_json::Value;
use slopedem::{start, ServiceConfig};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The sliding-block example and its expectation.
pub const SLIDING_BLOCK: &str = include_str!("../../../examples/sliding-block.json");
pub const SLIDING_BLOCK_EXPECT: &str = include_str!("../../../examples/sliding-block.expect.json");

/// The sliding block with `control` fields replaced (e.g. a longer duration).
pub fn sliding_block_with(control: Value) -> String {
    let mut scene: Value = serde_json::from_str(SLIDING_BLOCK).expect("example is JSON");
    for (k, v) in control.as_object().expect("control patch is an object") {
        scene["control"][k] = v.clone();
    }
    serde_json::to_string(&scene).expect("scene serialises")
}

/// Which job store a test runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoreKind {
    Sqlite,
    Postgres,
}

/// The lease of the PostgreSQL test servers: short, so a crashed server's job runs again soon,
/// yet three renewals long, so a loaded 2-core machine does not lose leases of live servers.
pub const TEST_LEASE: Duration = Duration::from_secs(5);

/// A fresh database for one test: a SQLite file in a temporary directory, or a new database on
/// the test PostgreSQL server (see `pg.rs`). `path` is what `--db` takes: the file, or the URL.
pub struct TestDb {
    _dir: Option<tempfile::TempDir>,
    _pg: Option<super::pg::PgDatabase>,
    pub kind: StoreKind,
    pub path: PathBuf,
}

impl TestDb {
    pub fn sqlite() -> TestDb {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("slopedem.db");
        TestDb {
            _dir: Some(dir),
            _pg: None,
            kind: StoreKind::Sqlite,
            path,
        }
    }

    /// A new PostgreSQL database; panics (the test fails) when there is no server.
    pub fn postgres() -> TestDb {
        let db = super::pg::PgDatabase::create();
        TestDb {
            _dir: None,
            path: PathBuf::from(&db.url),
            _pg: Some(db),
            kind: StoreKind::Postgres,
        }
    }

    /// The URL of a PostgreSQL test database.
    pub fn url(&self) -> &str {
        self.path.to_str().expect("URL is UTF-8")
    }

    /// Opens the store directly (migrations applied), as a server would.
    pub async fn open_store(&self) -> slopedem::store::DynStore {
        let pg = slopedem::store::PgOptions {
            lease: TEST_LEASE,
            host: "test-store".into(),
            max_connections: 8,
        };
        slopedem::store::open_db(&self.path, pg, slopedem::store::Durability::Full)
            .await
            .expect("store opens")
    }

    /// Lets every lease of a running job run out now (PostgreSQL; SQLite has no leases), as if
    /// `TEST_LEASE` had passed since their server crashed.
    pub async fn let_leases_run_out(&self) {
        if self.kind == StoreKind::Postgres {
            let pool = sqlx::PgPool::connect(self.url()).await.expect("connect");
            sqlx::query(
                "UPDATE jobs SET lease_expires_at = now() - interval '1 millisecond' WHERE status = 'running'",
            )
            .execute(&pool)
            .await
            .expect("expire leases");
            pool.close().await;
        }
    }
}

/// Runs each listed `async fn name(db: TestDb)` once per store, as the tests
/// `sqlite::name` and `postgres::name`: the same body on both.
#[macro_export]
macro_rules! both_stores {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $(
                #[tokio::test]
                async fn $name() {
                    super::$name($crate::service::harness::TestDb::sqlite()).await
                }
            )*
        }
        mod postgres {
            $(
                #[tokio::test]
                async fn $name() {
                    super::$name($crate::service::harness::TestDb::postgres()).await
                }
            )*
        }
    };
}

/// [`both_stores!`] for blocking tests: each listed `fn name(db: TestDb)` runs once per
/// store, as `sqlite_blocking::name` and `postgres_blocking::name`.
#[macro_export]
macro_rules! both_stores_blocking {
    ($($name:ident),* $(,)?) => {
        mod sqlite_blocking {
            $(
                #[test]
                fn $name() {
                    super::$name($crate::service::harness::TestDb::sqlite())
                }
            )*
        }
        mod postgres_blocking {
            $(
                #[test]
                fn $name() {
                    super::$name($crate::service::harness::TestDb::postgres())
                }
            )*
        }
    };
}

/// A service config for tests: ephemeral port, fast flushes and polls, one solver thread, a
/// short lease (PostgreSQL).
pub fn config(db: &Path) -> ServiceConfig {
    let mut c = ServiceConfig::new(db);
    c.bind = "127.0.0.1:0".to_string();
    c.threads = Some(1);
    c.flush_interval = Duration::from_millis(100);
    c.poll_interval = Duration::from_millis(50);
    c.lease = TEST_LEASE;
    c
}

enum Stop {
    Graceful,
    Crash,
}

/// A running server on its own runtime thread.
pub struct Server {
    pub addr: SocketAddr,
    stop: Option<std::sync::mpsc::Sender<Stop>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Starts the service and waits until it listens.
    pub fn start(config: ServiceConfig) -> Server {
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let (stop_tx, stop_rx) = std::sync::mpsc::channel::<Stop>();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .expect("runtime");
            let service = match rt.block_on(start(config)) {
                Ok(s) => s,
                Err(e) => {
                    let _ = addr_tx.send(Err(format!("{e:#}")));
                    return;
                }
            };
            let _ = addr_tx.send(Ok(service.addr()));
            match stop_rx.recv() {
                Ok(Stop::Graceful) => rt.block_on(service.shutdown()).expect("clean shutdown"),
                // A crash: drop every task where it stands, no requeue, no clean close.
                Ok(Stop::Crash) | Err(_) => {
                    drop(service);
                    rt.shutdown_background();
                }
            }
        });
        let addr = addr_rx
            .recv()
            .expect("server thread")
            .expect("service starts");
        Server {
            addr,
            stop: Some(stop_tx),
            thread: Some(thread),
        }
    }

    /// The base URL.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Clean stop (as on SIGTERM); waits until it is done.
    pub fn shutdown(mut self) {
        self.stop_with(Stop::Graceful);
    }

    /// Simulated crash: every task of the server is dropped without any clean-up.
    pub fn crash(mut self) {
        self.stop_with(Stop::Crash);
    }

    fn stop_with(&mut self, how: Stop) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(how);
        }
        if let Some(t) = self.thread.take() {
            t.join().expect("server thread ends");
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop_with(Stop::Crash);
    }
}

/// openapi.yaml parsed, with compiled response validators.
pub struct Spec {
    pub doc: Value,
    validators: Mutex<HashMap<String, Arc<jsonschema::Validator>>>,
}

/// The one parsed openapi.yaml of the test binary.
pub fn spec() -> &'static Spec {
    static SPEC: OnceLock<Spec> = OnceLock::new();
    SPEC.get_or_init(|| {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml"))
            .expect("openapi.yaml");
        let doc: Value = serde_yaml::from_str(&text).expect("openapi.yaml is YAML");
        Spec {
            doc,
            validators: Mutex::new(HashMap::new()),
        }
    })
}

impl Spec {
    /// Follows a `$ref` into components (for responses and parameters).
    pub fn resolve<'a>(&'a self, v: &'a Value) -> &'a Value {
        match v.get("$ref").and_then(Value::as_str) {
            Some(r) => {
                let pointer = r.strip_prefix('#').expect("local $ref");
                self.resolve(
                    self.doc
                        .pointer(pointer)
                        .unwrap_or_else(|| panic!("dangling $ref {r}")),
                )
            }
            None => v,
        }
    }

    /// The documented response of an operation for a status.
    pub fn response(&self, method: &str, template: &str, status: u16) -> &Value {
        let op = self.doc["paths"][template]
            .get(method.to_ascii_lowercase())
            .unwrap_or_else(|| panic!("{method} {template} is not in openapi.yaml"));
        let r = op["responses"]
            .get(status.to_string())
            .or_else(|| op["responses"].get("default"))
            .unwrap_or_else(|| {
                panic!(
                    "{method} {template} answered {status}, which openapi.yaml does not document"
                )
            });
        self.resolve(r)
    }

    /// Checks that a body is an `Error` document.
    pub fn check_error(&self, body: &str) {
        let mut root = serde_json::json!({"$ref": "#/components/schemas/Error"});
        root["components"] = self.doc["components"].clone();
        let validator = jsonschema::draft202012::new(&root).expect("Error schema compiles");
        let instance: Value =
            serde_json::from_str(body).unwrap_or_else(|e| panic!("not JSON ({e}): {body}"));
        assert!(
            validator.is_valid(&instance),
            "not an Error document: {body}"
        );
    }

    /// Checks a response body against the schema openapi.yaml gives for it.
    pub fn check(&self, method: &str, template: &str, status: u16, content_type: &str, body: &str) {
        let response = self.response(method, template, status);
        let media = content_type.split(';').next().unwrap_or("").trim();
        let content = response
            .get("content")
            .and_then(|c| c.get(media))
            .unwrap_or_else(|| {
                panic!("{method} {template} {status}: content type {media:?} is not documented")
            });
        if media != "application/json" {
            return;
        }
        let key = format!("{method} {template} {status}");
        let validator = {
            let mut cache = self.validators.lock().expect("validator cache");
            cache
                .entry(key.clone())
                .or_insert_with(|| {
                    let mut root = content["schema"].clone();
                    root["components"] = self.doc["components"].clone();
                    Arc::new(
                        jsonschema::draft202012::new(&root)
                            .unwrap_or_else(|e| panic!("{key}: bad schema: {e}")),
                    )
                })
                .clone()
        };
        let instance: Value = serde_json::from_str(body)
            .unwrap_or_else(|e| panic!("{key}: body is not JSON ({e}): {body}"));
        let errors: Vec<String> = validator
            .iter_errors(&instance)
            .map(|e| format!("{} at {}", e, e.instance_path))
            .collect();
        assert!(
            errors.is_empty(),
            "{key}: response does not match openapi.yaml:\n{}\nbody: {body}",
            errors.join("\n")
        );
    }
}

/// A response, already checked against openapi.yaml.
#[derive(Debug)]
pub struct Reply {
    pub status: u16,
    pub headers: reqwest::header::HeaderMap,
    pub text: String,
    pub json: Value,
}

impl Reply {
    /// The error code of an error response.
    pub fn code(&self) -> &str {
        self.json["error"]["code"].as_str().unwrap_or("")
    }

    /// The error path of an error response.
    pub fn path(&self) -> Option<&str> {
        self.json["error"]["path"].as_str()
    }
}

/// An HTTP client for one server.
#[derive(Clone)]
pub struct Client {
    http: reqwest::Client,
    base: String,
    token: Option<String>,
}

impl Client {
    pub fn new(server: &Server) -> Client {
        Client::for_url(&server.url())
    }

    pub fn for_url(base: &str) -> Client {
        Client {
            http: reqwest::Client::new(),
            base: base.to_string(),
            token: None,
        }
    }

    pub fn with_token(mut self, token: &str) -> Client {
        self.token = Some(token.to_string());
        self
    }

    /// Sends a request to `template` with `{..}` replaced by `args` in order, plus `query`,
    /// and checks the response against openapi.yaml.
    pub async fn call(
        &self,
        method: &str,
        template: &str,
        args: &[&str],
        query: &str,
        body: Option<Vec<u8>>,
        headers: &[(&str, &str)],
    ) -> Reply {
        let mut path = template.to_string();
        for a in args {
            let start = path.find('{').expect("template has a parameter");
            let end = path[start..].find('}').expect("closed parameter") + start;
            path.replace_range(start..=end, a);
        }
        let url = if query.is_empty() {
            format!("{}{path}", self.base)
        } else {
            format!("{}{path}?{query}", self.base)
        };
        let m = reqwest::Method::from_bytes(method.as_bytes()).expect("method");
        let mut req = self.http.request(m, &url);
        if let Some(t) = &self.token {
            req = req.bearer_auth(t);
        }
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        if let Some(b) = body {
            req = req.header("content-type", "application/json").body(b);
        }
        let resp = req
            .send()
            .await
            .unwrap_or_else(|e| panic!("{method} {url}: {e}"));
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let text = resp.text().await.expect("body");
        let content_type = headers
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        let documented = spec().doc["paths"]
            .get(template)
            .and_then(|p| p.get(method.to_ascii_lowercase()));
        if documented.is_some() {
            spec().check(method, template, status, &content_type, &text);
        } else {
            // Undocumented routes and methods answer in the error shape.
            spec().check_error(&text);
        }
        let json = serde_json::from_str(&text).unwrap_or(Value::Null);
        Reply {
            status,
            headers,
            text,
            json,
        }
    }

    pub async fn get(&self, template: &str, args: &[&str], query: &str) -> Reply {
        self.call("GET", template, args, query, None, &[]).await
    }

    pub async fn post(&self, template: &str, args: &[&str], body: Option<&str>) -> Reply {
        self.call(
            "POST",
            template,
            args,
            "",
            body.map(|b| b.as_bytes().to_vec()),
            &[],
        )
        .await
    }

    /// Submits a scene; asserts 202 and returns the job id.
    pub async fn submit(&self, scene: &str) -> String {
        let r = self.post("/v1/jobs", &[], Some(scene)).await;
        assert_eq!(r.status, 202, "{}", r.text);
        r.json["id"].as_str().expect("id").to_string()
    }

    /// Polls the job until `done(job)` or the timeout; returns the last job document.
    pub async fn wait_for(
        &self,
        id: &str,
        timeout: Duration,
        done: impl Fn(&Value) -> bool,
    ) -> Value {
        let t0 = Instant::now();
        loop {
            let r = self.get("/v1/jobs/{id}", &[id], "").await;
            assert_eq!(r.status, 200, "{}", r.text);
            if done(&r.json) {
                return r.json;
            }
            assert!(
                t0.elapsed() < timeout,
                "job {id} did not get there in {timeout:?}: {}",
                r.text
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits until the job is done, failed or cancelled.
    pub async fn wait_finished(&self, id: &str, timeout: Duration) -> Value {
        self.wait_for(id, timeout, |j| {
            matches!(j["status"].as_str(), Some("done" | "failed" | "cancelled"))
        })
        .await
    }

    /// Every energy record of a job, following `next_from_step`.
    pub async fn all_energy(&self, id: &str, limit: u32) -> Vec<Value> {
        let mut records = Vec::new();
        let mut from = 0u64;
        loop {
            let r = self
                .get(
                    "/v1/jobs/{id}/energy",
                    &[id],
                    &format!("from_step={from}&limit={limit}"),
                )
                .await;
            assert_eq!(r.status, 200, "{}", r.text);
            records.extend(
                r.json["records"]
                    .as_array()
                    .expect("records")
                    .iter()
                    .cloned(),
            );
            match r.json["next_from_step"].as_u64() {
                Some(next) => from = next,
                None => return records,
            }
        }
    }
}

/// The scene run in-process on one thread: what the service must reproduce bit for bit.
pub fn in_process(scene: &str) -> slopedem_solver::result::ResultDoc {
    let scene = slopedem_solver::scene::parse_scene(scene).expect("scene parses");
    slopedem_solver::analysis::run(
        scene,
        &slopedem_solver::analysis::RunOptions {
            threads: Some(1),
            max_wall_seconds: None,
            stream_energy: false,
            max_history_records: None,
            interrupt: Default::default(),
        },
        &mut slopedem_solver::analysis::NoObserver,
    )
    .expect("run")
}

/// Spawns the real `slopedem serve` binary on 127.0.0.1 (a free port) with `args` after
/// `--bind`, and returns the child and its base URL, read from the line it prints once it
/// listens (`slopedem listening on URL`).
pub fn spawn_serve(args: &[&std::ffi::OsStr]) -> (std::process::Child, String) {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["serve", "--bind", "127.0.0.1:0"])
        .args(args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("slopedem serve starts");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("a line");
    let url = line
        .trim()
        .strip_prefix("slopedem listening on ")
        .unwrap_or_else(|| panic!("{args:?}: {line:?}"))
        .to_string();
    (child, url)
}
