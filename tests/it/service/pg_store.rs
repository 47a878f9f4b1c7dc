//! The PostgreSQL store's leases on their own: two stores (two "hosts") on one database.
//! A host whose lease ran out or was taken over cannot write any more, a token is never
//! accepted after a later claim (even one with the same attempt number), cancel works from any
//! host, and every claim leaves a lease record.

use super::harness::{TestDb, SLIDING_BLOCK};
use slopedem::store::{
    Finish, JobProgress, JobStatus, JobStore, LeaseState, NewJob, PgOptions, PgStore,
    ProgressBatch, Requeued, Submitted,
};
use slopedem_solver::result::EnergyRecord;
use std::process::Command;
use std::time::Duration;
use uuid::Uuid;

fn new_job() -> NewJob {
    NewJob {
        id: Uuid::now_v7(),
        label: "t".into(),
        scene: SLIDING_BLOCK.into(),
        scene_hash: "h".into(),
        body_hash: "b".into(),
        idempotency_key: None,
        solver_version: "test".into(),
        block_ids: None,
    }
}

fn batch(steps: std::ops::Range<u64>) -> ProgressBatch {
    ProgressBatch {
        energy: steps
            .clone()
            .map(|s| {
                (
                    0,
                    EnergyRecord {
                        step: s,
                        time: s as f64,
                        kinetic: 1.0,
                        kinetic_nonsliding: 0.0,
                        sliding_blocks: 0,
                    },
                )
            })
            .collect(),
        slide_flags: Vec::new(),
        progress: JobProgress {
            step: steps.end,
            ..JobProgress::default()
        },
        geometry: None,
        ..ProgressBatch::default()
    }
}

async fn host(db: &TestDb, name: &str, lease: Duration) -> PgStore {
    PgStore::open(
        db.url(),
        PgOptions {
            lease,
            host: name.into(),
            max_connections: 4,
        },
    )
    .await
    .expect("store opens")
}

const HELD: LeaseState = LeaseState::Held {
    cancel_requested: false,
};

#[tokio::test]
async fn a_host_whose_lease_was_taken_over_cannot_write_any_more() {
    let db = TestDb::postgres();
    let a = host(&db, "a", Duration::from_secs(30)).await;
    let b = host(&db, "b", Duration::from_secs(30)).await;
    let Submitted::Created(job) = a.submit(new_job()).await.unwrap() else {
        panic!("created")
    };
    let la = a.claim_next().await.unwrap().expect("a claims").lease;
    assert!(
        b.claim_next().await.unwrap().is_none(),
        "b waits: a holds it"
    );
    assert_eq!(a.record_progress(&la, &batch(0..10)).await.unwrap(), HELD);
    assert_eq!(a.renew(&la).await.unwrap(), HELD);

    // a stops renewing; once its lease has run out, b's next claim takes the job over.
    db.let_leases_run_out().await;
    let lb = b
        .claim_next()
        .await
        .unwrap()
        .expect("b takes it over")
        .lease;
    assert_eq!((lb.id, lb.attempt), (job.id, 2));
    assert_ne!(lb.token, la.token);
    let j = b.job(job.id).await.unwrap().unwrap();
    assert_eq!((j.status, j.progress.step), (JobStatus::Running, 0));
    assert_eq!(
        energy_rows(&db).await,
        0,
        "a's partial history went with the requeue"
    );

    // Every write of a is refused; b's go through.
    assert_eq!(
        a.record_progress(&la, &batch(10..20)).await.unwrap(),
        LeaseState::Lost
    );
    assert_eq!(a.renew(&la).await.unwrap(), LeaseState::Lost);
    assert_eq!(a.finish(&la, Finish::Failed("late")).await.unwrap(), None);
    assert_eq!(a.requeue(&la, true, "late").await.unwrap(), Requeued::Lost);
    assert_eq!(b.record_progress(&lb, &batch(0..5)).await.unwrap(), HELD);
    assert_eq!(energy_rows(&db).await, 5);

    // A clean requeue gives the attempt back, so the next claim has b's attempt number again;
    // b's token still does not let it write into that claim.
    assert_eq!(
        b.requeue(&lb, false, "shutdown").await.unwrap(),
        Requeued::Queued
    );
    let la2 = a.claim_next().await.unwrap().expect("a claims again").lease;
    assert_eq!(la2.attempt, lb.attempt);
    assert_eq!(
        b.record_progress(&lb, &batch(0..5)).await.unwrap(),
        LeaseState::Lost
    );
    assert_eq!(b.finish(&lb, Finish::Failed("stale")).await.unwrap(), None);
    assert_eq!(
        a.finish(&la2, Finish::Failed("for the test"))
            .await
            .unwrap(),
        Some(JobStatus::Failed)
    );

    // The lease history: who held which attempt, and how each ended.
    let rows: Vec<(i64, String, Option<String>)> =
        sqlx::query_as("SELECT attempt, host, end_reason FROM leases ORDER BY token")
            .fetch_all(a.pool())
            .await
            .unwrap();
    let rows: Vec<(i64, &str, Option<&str>)> = rows
        .iter()
        .map(|(n, h, r)| (*n, h.as_str(), r.as_deref()))
        .collect();
    assert_eq!(
        rows,
        vec![
            (1, "a", Some("expired")),
            (2, "b", Some("requeued")),
            (2, "a", Some("failed")),
        ]
    );
}

#[tokio::test]
async fn a_lease_that_ran_out_refuses_writes_before_anyone_takes_it_over() {
    let db = TestDb::postgres();
    let a = host(&db, "a", Duration::from_millis(300)).await;
    a.submit(new_job()).await.unwrap();
    let la = a.claim_next().await.unwrap().unwrap().lease;
    assert_eq!(a.record_progress(&la, &batch(0..3)).await.unwrap(), HELD);
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(
        a.record_progress(&la, &batch(3..6)).await.unwrap(),
        LeaseState::Lost
    );
    assert_eq!(a.renew(&la).await.unwrap(), LeaseState::Lost);
    // Start-up recovery of another host requeues it, attempt counted, history removed.
    let b = host(&db, "b", Duration::from_secs(30)).await;
    let rec = b.recover_interrupted().await.unwrap();
    assert_eq!(rec.requeued, vec![la.id]);
    let j = b.job(la.id).await.unwrap().unwrap();
    assert_eq!((j.status, j.attempts), (JobStatus::Queued, 1));
    assert_eq!(energy_rows(&db).await, 0);
}

#[tokio::test]
async fn cancel_reaches_the_running_host_from_any_host_and_a_dead_hosts_job_ends_cancelled() {
    let db = TestDb::postgres();
    let a = host(&db, "a", Duration::from_secs(30)).await;
    let b = host(&db, "b", Duration::from_secs(30)).await;
    let Submitted::Created(j1) = a.submit(new_job()).await.unwrap() else {
        panic!()
    };
    let Submitted::Created(j2) = a.submit(new_job()).await.unwrap() else {
        panic!()
    };
    let l1 = a.claim_next().await.unwrap().unwrap().lease;
    let l2 = a.claim_next().await.unwrap().unwrap().lease;
    assert_eq!((l1.id, l2.id), (j1.id, j2.id));
    // b cancels j1: a's next renewal learns of it.
    b.request_cancel(j1.id).await.unwrap();
    assert_eq!(
        a.renew(&l1).await.unwrap(),
        LeaseState::Held {
            cancel_requested: true
        }
    );
    assert_eq!(
        a.finish(&l1, Finish::Cancelled("by request"))
            .await
            .unwrap(),
        Some(JobStatus::Cancelled)
    );
    // b cancels j2, but a dies before it sees that: the reaper ends it as cancelled.
    b.request_cancel(j2.id).await.unwrap();
    db.let_leases_run_out().await;
    assert!(b.claim_next().await.unwrap().is_none());
    let j = b.job(j2.id).await.unwrap().unwrap();
    assert_eq!(j.status, JobStatus::Cancelled, "{j:?}");
}

async fn energy_rows(db: &TestDb) -> i64 {
    let pool = sqlx::PgPool::connect(db.url()).await.unwrap();
    let n = sqlx::query_scalar("SELECT count(*) FROM energy")
        .fetch_one(&pool)
        .await
        .unwrap();
    pool.close().await;
    n
}

#[test]
fn bench_http_measures_postgres_too() {
    let db = TestDb::postgres();
    let out = Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args([
            "bench",
            "http",
            "--requests",
            "200",
            "--concurrency",
            "4",
            "--energy-records",
            "20000",
            "--db",
            db.url(),
        ])
        .output()
        .expect("slopedem bench http");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(line["store"], "postgres");
    for route in ["get_job", "post_jobs"] {
        assert_eq!(line[route]["requests"], 200, "{route}");
        assert!(line[route]["per_second"].as_f64().unwrap() > 0.0, "{route}");
    }
    assert_eq!(line["energy_store"]["records"], 20000);
    assert!(line["energy_store"]["write_per_second"].as_f64().unwrap() > 0.0);
}
