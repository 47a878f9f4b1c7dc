//! The store on its own (a temp-file SQLite database, or a fresh PostgreSQL one): claims, fencing, recovery, attempts,
//! and that a reader never sees half a batch.

use super::harness::{TestDb, SLIDING_BLOCK};
use slopedem::store::{
    DynStore, EnergyQuery, Finish, JobProgress, JobStatus, LeaseState, NewJob, ProgressBatch,
    Requeued, SlideTransition, Submitted, MAX_ATTEMPTS,
};
use slopedem_solver::result::EnergyRecord;
use uuid::Uuid;

fn new_job(key: Option<&str>) -> NewJob {
    NewJob {
        id: Uuid::now_v7(),
        label: "t".into(),
        scene: SLIDING_BLOCK.into(),
        scene_hash: "h".into(),
        body_hash: "b".into(),
        idempotency_key: key.map(str::to_string),
        solver_version: "test".into(),
        block_ids: None,
    }
}

fn record(step: u64) -> EnergyRecord {
    EnergyRecord {
        step,
        time: step as f64 * 1e-4,
        kinetic: if step == 0 { -0.0 } else { step as f64 },
        kinetic_nonsliding: 0.0,
        sliding_blocks: 0,
    }
}

fn batch(steps: std::ops::Range<u64>) -> ProgressBatch {
    ProgressBatch {
        energy: steps.clone().map(|s| (0, record(s))).collect(),
        slide_flags: Vec::new(),
        progress: JobProgress {
            trial: 0,
            step: steps.end,
            time: 0.0,
            kinetic: 0.0,
            bracket: None,
        },
        geometry: None,
        ..ProgressBatch::default()
    }
}

async fn energy_count(store: &DynStore, id: Uuid) -> usize {
    store
        .energy(
            id,
            EnergyQuery {
                trial: 0,
                from_step: 0,
                to_step: None,
                limit: 1_000_000,
            },
        )
        .await
        .unwrap()
        .len()
}

async fn a_job_interrupted_three_times_stays_failed_and_partial_rows_go_with_each_requeue(
    db: TestDb,
) {
    let store = db.open_store().await;
    let Submitted::Created(job) = store.submit(new_job(None)).await.unwrap() else {
        panic!("created")
    };
    for attempt in 1..=MAX_ATTEMPTS {
        let claimed = store.claim_next().await.unwrap().expect("claimable");
        assert_eq!(claimed.lease.attempt, attempt);
        assert!(
            store.claim_next().await.unwrap().is_none(),
            "one job, one claim"
        );
        let state = store
            .record_progress(&claimed.lease, &batch(0..10))
            .await
            .unwrap();
        assert_eq!(
            state,
            LeaseState::Held {
                cancel_requested: false
            }
        );
        assert_eq!(energy_count(&store, job.id).await, 10);
        // The server "crashes" here; the next start recovers (on PostgreSQL, once the lease
        // has run out).
        db.let_leases_run_out().await;
        let recovery = store.recover_interrupted().await.unwrap();
        let now = store.job(job.id).await.unwrap().unwrap();
        if attempt < MAX_ATTEMPTS {
            assert_eq!(
                energy_count(&store, job.id).await,
                0,
                "partial history removed with the requeue"
            );
            assert_eq!(recovery.requeued, vec![job.id]);
            assert_eq!(now.status, JobStatus::Queued);
        } else {
            assert_eq!(recovery.failed, vec![job.id]);
            assert_eq!(now.status, JobStatus::Failed);
            assert!(
                now.error.as_deref().unwrap().contains("3 times"),
                "{:?}",
                now.error
            );
            assert_eq!(
                energy_count(&store, job.id).await,
                10,
                "the last attempt's history is kept"
            );
        }
        // The lease of the interrupted attempt is dead.
        let stale = store
            .record_progress(&claimed.lease, &batch(10..20))
            .await
            .unwrap();
        assert_eq!(stale, LeaseState::Lost);
        assert_eq!(
            store
                .finish(&claimed.lease, Finish::Failed("late"))
                .await
                .unwrap(),
            None
        );
    }
    assert!(
        store.claim_next().await.unwrap().is_none(),
        "a failed job is not claimed again"
    );
    assert_eq!(
        store.recover_interrupted().await.unwrap(),
        Default::default()
    );
}

async fn requeue_after_a_store_error_counts_and_after_shutdown_does_not(db: TestDb) {
    let store = db.open_store().await;
    let Submitted::Created(job) = store.submit(new_job(Some("k"))).await.unwrap() else {
        panic!()
    };
    let c = store.claim_next().await.unwrap().unwrap();
    assert_eq!(
        store.requeue(&c.lease, false, "shutdown").await.unwrap(),
        Requeued::Queued
    );
    assert_eq!(store.job(job.id).await.unwrap().unwrap().attempts, 0);
    for _ in 0..MAX_ATTEMPTS - 1 {
        let c = store.claim_next().await.unwrap().unwrap();
        assert_eq!(
            store.requeue(&c.lease, true, "disk full").await.unwrap(),
            Requeued::Queued
        );
    }
    let c = store.claim_next().await.unwrap().unwrap();
    assert_eq!(
        store.requeue(&c.lease, true, "disk full").await.unwrap(),
        Requeued::Failed
    );
    let failed = store.job(job.id).await.unwrap().unwrap();
    assert_eq!(failed.status, JobStatus::Failed);
    assert!(failed
        .error
        .unwrap()
        .starts_with("disk full (attempt 3 of 3"));
    // Idempotent submission still finds it.
    assert!(
        matches!(store.submit(new_job(Some("k"))).await.unwrap(), Submitted::Existing(j) if j.id == job.id)
    );
}

async fn two_stores_claiming_at_once_never_share_a_job(db: TestDb) {
    let a = db.open_store().await;
    let b = db.open_store().await;
    for _ in 0..40 {
        a.submit(new_job(None)).await.unwrap();
    }
    let mut tasks = Vec::new();
    for s in [a.clone(), b.clone(), a.clone(), b.clone()] {
        tasks.push(tokio::spawn(async move {
            let mut got = Vec::new();
            while let Some(c) = s.claim_next().await.unwrap() {
                got.push(c.lease.id);
            }
            got
        }));
    }
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.unwrap());
    }
    let n = all.len();
    all.sort();
    all.dedup();
    assert_eq!((n, all.len()), (40, 40));
}

async fn readers_never_see_half_a_batch_and_floats_round_trip_exactly(db: TestDb) {
    let store = db.open_store().await;
    let Submitted::Created(job) = store.submit(new_job(None)).await.unwrap() else {
        panic!()
    };
    let c = store.claim_next().await.unwrap().unwrap();
    const BATCH: u64 = 700;
    const BATCHES: u64 = 30;
    let writer = {
        let store = store.clone();
        tokio::spawn(async move {
            for i in 0..BATCHES {
                let mut b = batch(i * BATCH..(i + 1) * BATCH);
                b.slide_flags.push(SlideTransition {
                    trial: 0,
                    step: i * BATCH,
                    block_index: 1,
                    block_id: "b1".into(),
                    sliding: i % 2 == 0,
                });
                store.record_progress(&c.lease, &b).await.unwrap();
            }
        })
    };
    let mut observations = 0;
    while !writer.is_finished() {
        let n = energy_count(&store, job.id).await as u64;
        assert_eq!(n % BATCH, 0, "a reader saw {n} records: half a batch");
        let p = store.job(job.id).await.unwrap().unwrap().progress.step;
        assert!(p >= n, "progress {p} behind the stored records {n}");
        observations += 1;
    }
    writer.await.unwrap();
    assert!(observations > 1);
    let all = store
        .energy(
            job.id,
            EnergyQuery {
                trial: 0,
                from_step: 0,
                to_step: None,
                limit: 100_000,
            },
        )
        .await
        .unwrap();
    assert_eq!(all.len() as u64, BATCH * BATCHES);
    assert!(all
        .iter()
        .all(|r| *r == record(r.step) && r.time.to_bits() == record(r.step).time.to_bits()));
    assert_eq!(
        all[0].kinetic.to_bits(),
        (-0.0f64).to_bits(),
        "-0.0 keeps its sign"
    );

    // The flag at any step is the last transition at or before it.
    let ids = vec!["base".to_string(), "b1".to_string()];
    for (step, want) in [
        (0, true),
        (BATCH - 1, true),
        (BATCH, false),
        (2 * BATCH + 5, true),
    ] {
        let flags = store.slide_flags_at(job.id, 0, step, &ids).await.unwrap();
        assert_eq!(flags.len(), 2);
        assert!(!flags[0].sliding);
        assert_eq!(flags[1].sliding, want, "step {step}");
    }
}

crate::both_stores!(
    a_job_interrupted_three_times_stays_failed_and_partial_rows_go_with_each_requeue,
    requeue_after_a_store_error_counts_and_after_shutdown_does_not,
    two_stores_claiming_at_once_never_share_a_job,
    readers_never_see_half_a_batch_and_floats_round_trip_exactly,
);

/// Every pooled connection commits with synchronous=FULL (issue 19, item 11): an
/// acknowledged submission or finish is on disk before the answer, power loss included.
#[tokio::test]
async fn every_connection_commits_durably_with_synchronous_full() {
    let db = TestDb::sqlite();
    let store = std::sync::Arc::new(slopedem::store::SqliteStore::open(&db.path).await.unwrap());
    // Ask several connections at once, so the answer does not come from one alone.
    let answers = futures_join(store.clone(), 6).await;
    assert!(
        answers.iter().all(|s| *s == 2),
        "PRAGMA synchronous: {answers:?} (2 = FULL)"
    );
    slopedem::store::JobStore::close(&*store).await.unwrap();
}

async fn futures_join(store: std::sync::Arc<slopedem::store::SqliteStore>, n: usize) -> Vec<i64> {
    let tasks: Vec<_> = (0..n)
        .map(|_| {
            let s = store.clone();
            tokio::spawn(async move { s.synchronous().await.unwrap() })
        })
        .collect();
    let mut out = Vec::new();
    for t in tasks {
        out.push(t.await.unwrap());
    }
    out
}
