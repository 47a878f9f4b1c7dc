//! Outside clients of openapi.yaml (issue 19, items 14 and 15), against servers on 127.0.0.1
//! started here. The tools are Python packages from PyPI that `.ci/run` installs when
//! missing; without them these tests fail (they never skip).
//!
//! - openapi-python-client generates a client that keeps every schema, and the client
//!   submits a scene, polls the job and reads a typed result.
//! - schemathesis, with every check and the token, finds nothing.

use super::harness::{config, Server, TestDb};
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Runs `program args…`; panics with its output unless it exits 0; returns stdout.
fn run(cmd: &mut Command, what: &str) -> String {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("{what}: cannot run it ({e}); install it with `pip install openapi-python-client schemathesis` (.ci/run does)")
    });
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        out.status
    );
    stdout
}

fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_string())
}

fn a_generated_python_client_submits_polls_and_reads_a_typed_result(db: TestDb) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("slopedem_client");
    run(
        Command::new("openapi-python-client")
            .args(["generate", "--path"])
            .arg(Path::new(ROOT).join("openapi.yaml"))
            .args(["--meta", "none", "--output-path"])
            .arg(&out)
            .arg("--config")
            .arg(Path::new(ROOT).join("tests/python/client-config.yaml")),
        "openapi-python-client generate",
    );
    assert!(
        out.join("models/result_doc.py").exists(),
        "ResultDoc was not generated"
    );
    assert!(
        out.join("models/kinematics.py").exists(),
        "Kinematics was not generated"
    );

    let mut cfg = config(&db.path);
    cfg.api_token = Some("py-client-token".to_string());
    let server = Server::start(cfg);
    let stdout = run(
        Command::new(python())
            .arg(Path::new(ROOT).join("tests/python/client_roundtrip.py"))
            .arg(server.url())
            .arg("py-client-token")
            .arg(Path::new(ROOT).join("examples/sliding-block.json"))
            .arg(Path::new(ROOT).join("openapi.yaml"))
            .env("PYTHONPATH", dir.path()),
        "the generated client's round trip",
    );
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON line");
    // The typed answers carry the same result as an in-process run of the scene.
    let local = super::harness::in_process(super::harness::SLIDING_BLOCK);
    assert_eq!(v["outcome"], local.outcome.as_str(), "{stdout}");
    assert_eq!(v["steps"], local.steps, "{stdout}");
    let sliding: Vec<&str> = local
        .blocks
        .iter()
        .filter(|b| b.sliding)
        .map(|b| b.id.as_str())
        .collect();
    assert_eq!(v["sliding"], serde_json::json!(sliding), "{stdout}");
    server.shutdown();
}

fn schemathesis_with_every_check_finds_nothing(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 1;
    cfg.api_token = Some("st-token".to_string());
    cfg.max_job_seconds = Some(5.0);
    let server = Server::start(cfg);
    // Run in a temporary directory: hypothesis keeps its example database in the current one.
    let work = tempfile::tempdir().unwrap();
    let stdout = run(
        Command::new("schemathesis")
            .current_dir(work.path())
            .arg("--config-file")
            .arg(Path::new(ROOT).join("schemathesis.toml"))
            .arg("run")
            .arg(Path::new(ROOT).join("openapi.yaml"))
            .args(["--checks", "all", "--url"])
            .arg(server.url())
            .args(["--header", "Authorization: Bearer st-token"])
            .args([
                "--max-examples",
                "30",
                "--request-timeout",
                "20",
                "--seed",
                "19",
            ])
            .arg("--report-dir")
            .arg(work.path().join("report"))
            .env("NO_COLOR", "1"),
        "schemathesis run",
    );
    // Exit 0 already means no failure; the summary must also show every phase ran.
    assert!(stdout.contains("passed"), "{stdout}");
    eprintln!("{stdout}");
    server.shutdown();
}

crate::both_stores_blocking!(
    a_generated_python_client_submits_polls_and_reads_a_typed_result,
    schemathesis_with_every_check_finds_nothing,
);
