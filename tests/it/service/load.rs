//! 50 submissions from 8 concurrent clients: every job finishes, none lost or duplicated.

use super::harness::{config, sliding_block_with, Client, Server, TestDb};
use serde_json::json;
use std::collections::BTreeSet;
use std::time::Duration;

async fn fifty_concurrent_submissions_all_finish_once(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 2;
    let server = Server::start(cfg);
    let scene = sliding_block_with(json!({"duration": 0.05}));

    let mut tasks = Vec::new();
    for t in 0..8 {
        let c = Client::new(&server);
        let scene = scene.clone();
        tasks.push(tokio::spawn(async move {
            let mut ids = Vec::new();
            for i in (t..50).step_by(8) {
                // Every other submission carries a key and is sent twice: a retry.
                if i % 2 == 0 {
                    let key = format!("load-{i}");
                    let h = [("Idempotency-Key", key.as_str())];
                    let a = c
                        .call(
                            "POST",
                            "/v1/jobs",
                            &[],
                            "",
                            Some(scene.clone().into_bytes()),
                            &h,
                        )
                        .await;
                    let b = c
                        .call(
                            "POST",
                            "/v1/jobs",
                            &[],
                            "",
                            Some(scene.clone().into_bytes()),
                            &h,
                        )
                        .await;
                    assert_eq!((a.status, b.status), (202, 200), "{} {}", a.text, b.text);
                    assert_eq!(a.json["id"], b.json["id"]);
                    ids.push(a.json["id"].as_str().unwrap().to_string());
                } else {
                    ids.push(c.submit(&scene).await);
                }
            }
            ids
        }));
    }
    let mut submitted = Vec::new();
    for t in tasks {
        submitted.extend(t.await.unwrap());
    }
    assert_eq!(submitted.len(), 50);
    let unique: BTreeSet<String> = submitted.iter().cloned().collect();
    assert_eq!(unique.len(), 50, "every submission got its own job");

    let c = Client::new(&server);
    let mut series_len = None;
    for id in &submitted {
        let job = c.wait_finished(id, Duration::from_secs(120)).await;
        assert_eq!(job["status"], "done", "{job}");
        assert_eq!(job["attempts"], 1, "{job}");
        let energy = c.get("/v1/jobs/{id}/energy", &[id], "limit=100000").await;
        let steps: Vec<u64> = energy.json["records"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["step"].as_u64().unwrap())
            .collect();
        assert!(
            steps.windows(2).all(|w| w[0] < w[1]),
            "job {id}: steps repeat or go back"
        );
        // The same scene gives the same series for every job.
        assert_eq!(
            *series_len.get_or_insert(steps.len()),
            steps.len(),
            "job {id}"
        );
    }

    let mut listed = Vec::new();
    let mut query = "status=done&limit=16".to_string();
    loop {
        let page = c.get("/v1/jobs", &[], &query).await;
        listed.extend(
            page.json["jobs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|j| j["id"].as_str().unwrap().to_string()),
        );
        match page.json["next_cursor"].as_str() {
            Some(cur) => query = format!("status=done&limit=16&cursor={cur}"),
            None => break,
        }
    }
    assert_eq!(listed.len(), 50, "the list holds each job once");
    assert_eq!(listed.iter().cloned().collect::<BTreeSet<_>>(), unique);
    server.shutdown();
}

crate::both_stores!(fifty_concurrent_submissions_all_finish_once,);
