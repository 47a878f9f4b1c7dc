//! Every bad input gets its status in the contract's error shape, naming the field, and the
//! server keeps serving. These run with no workers: jobs stay queued.

use super::harness::{config, Client, Server, TestDb, SLIDING_BLOCK};
use serde_json::Value;

async fn assert_error(r: super::harness::Reply, status: u16, code: &str, path: Option<&str>) {
    assert_eq!(r.status, status, "{}", r.text);
    assert_eq!(r.code(), code, "{}", r.text);
    assert_eq!(r.path(), path, "{}", r.text);
    assert!(
        r.json["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty()),
        "{}",
        r.text
    );
}

fn scene_with(patch: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(SLIDING_BLOCK).unwrap();
    patch(&mut v);
    v.to_string()
}

async fn bad_bodies_are_400_422_413_with_the_json_path(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.max_body_bytes = 200 * 1024;
    let server = Server::start(cfg);
    let c = Client::new(&server);

    let r = c.post("/v1/jobs", &[], Some("{\"version\": 1, ")).await;
    assert_eq!(r.status, 400, "{}", r.text);
    assert_eq!(r.code(), "malformed_json");
    assert!(
        r.json["error"]["message"]
            .as_str()
            .unwrap()
            .contains("line 1"),
        "{}",
        r.text
    );
    let r = c
        .call(
            "POST",
            "/v1/jobs",
            &[],
            "",
            Some(vec![0xff, 0xfe, b'{']),
            &[],
        )
        .await;
    assert_error(r, 400, "malformed_json", Some("")).await;

    let bad_friction = scene_with(|v| v["joints"]["default"]["friction_deg"] = 95.0.into());
    let r = c.post("/v1/jobs", &[], Some(&bad_friction)).await;
    assert_error(r, 422, "invalid_scene", Some("joints.default.friction_deg")).await;
    let misspelt = scene_with(|v| v["joints"]["default"]["frictoin_deg"] = 20.0.into());
    let r = c.post("/v1/jobs", &[], Some(&misspelt)).await;
    assert_eq!((r.status, r.code()), (422, "invalid_scene"), "{}", r.text);
    assert!(
        r.path().is_some_and(|p| p.starts_with("joints.default")),
        "{}",
        r.text
    );
    let r = c.post("/v1/jobs", &[], Some("[1, 2]")).await;
    assert_eq!((r.status, r.code()), (422, "invalid_scene"), "{}", r.text);

    // Over the limit: padded with whitespace, so it would be a valid scene otherwise.
    let big = format!("{}{}", SLIDING_BLOCK, " ".repeat(210 * 1024));
    let r = c.post("/v1/jobs", &[], Some(&big)).await;
    assert_error(r, 413, "payload_too_large", Some("")).await;

    // Nothing of the above was stored, and the server still serves.
    let list = c.get("/v1/jobs", &[], "").await;
    assert_eq!(
        list.json["jobs"].as_array().unwrap().len(),
        0,
        "{}",
        list.text
    );
    let id = c.submit(SLIDING_BLOCK).await;
    let job = c.get("/v1/jobs/{id}", &[&id], "").await;
    assert_eq!(job.json["status"], "queued");
    server.shutdown();
}

async fn unknown_jobs_bad_parameters_and_wrong_states(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let id = c.submit(SLIDING_BLOCK).await;

    // Unknown job ids, well-formed or not, are 404 on every job route.
    let unknown = uuid::Uuid::now_v7().to_string();
    for template in [
        "/v1/jobs/{id}",
        "/v1/jobs/{id}/energy",
        "/v1/jobs/{id}/slides",
        "/v1/jobs/{id}/blocks",
        "/v1/jobs/{id}/summary",
        "/v1/jobs/{id}/result",
        "/v1/jobs/{id}/scene",
    ] {
        for bad in [unknown.as_str(), "not-a-uuid"] {
            assert_error(
                c.get(template, &[bad], "").await,
                404,
                "job_not_found",
                Some("id"),
            )
            .await;
        }
    }
    assert_error(
        c.post("/v1/jobs/{id}/cancel", &[&unknown], None).await,
        404,
        "job_not_found",
        Some("id"),
    )
    .await;

    // Query parameters: each rejection names the parameter.
    let energy = "/v1/jobs/{id}/energy";
    for (query, name) in [
        ("limit=0", "limit"),
        ("limit=100001", "limit"),
        ("limit=ten", "limit"),
        ("from_step=-1", "from_step"),
        ("to_step=1.5", "to_step"),
        ("trial=x", "trial"),
        ("format=xml", "format"),
        ("from_stpe=3", "from_stpe"),
        ("limit=1&limit=2", "limit"),
    ] {
        let r = c.get(energy, &[&id], query).await;
        assert_error(r, 400, "invalid_parameter", Some(name)).await;
    }
    // An empty step range is an empty page, not an error (openapi.yaml cannot say "to_step
    // not before from_step", so the server does not ask it).
    let r = c.get(energy, &[&id], "from_step=5&to_step=4").await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(r.json["records"].as_array().unwrap().len(), 0);
    assert_eq!(r.json["next_from_step"], Value::Null);
    for (query, name) in [
        ("status=finished", "status"),
        ("status=", "status"),
        ("status=queued,,done", "status"),
        ("status=%20queued", "status"),
        ("limit=0", "limit"),
        ("cursor=abc", "cursor"),
        ("page=2", "page"),
    ] {
        assert_error(
            c.get("/v1/jobs", &[], query).await,
            400,
            "invalid_parameter",
            Some(name),
        )
        .await;
    }
    assert_error(
        c.get("/v1/jobs/{id}/slides", &[&id], "step=last").await,
        400,
        "invalid_parameter",
        Some("step"),
    )
    .await;

    // Results of a job that is not done; slide flags at a step not reached.
    for template in [
        "/v1/jobs/{id}/blocks",
        "/v1/jobs/{id}/summary",
        "/v1/jobs/{id}/result",
    ] {
        assert_error(
            c.get(template, &[&id], "").await,
            409,
            "result_not_ready",
            Some("id"),
        )
        .await;
    }
    assert_error(
        c.get("/v1/jobs/{id}/slides", &[&id], "step=10").await,
        409,
        "step_not_reached",
        Some("step"),
    )
    .await;
    let r = c.get("/v1/jobs/{id}/slides", &[&id], "step=0").await;
    assert_eq!(r.status, 200, "{}", r.text);
    let flags = r.json["blocks"].as_array().unwrap();
    assert_eq!(flags.len(), 2, "both scene blocks are listed: {}", r.text);
    assert!(flags.iter().all(|f| f["sliding"] == false));
    let r = c.get("/v1/jobs/{id}/energy", &[&id], "").await;
    assert_eq!(r.json["records"].as_array().unwrap().len(), 0);
    assert_eq!(
        r.json["next_from_step"], 0,
        "a queued job's series continues at 0"
    );

    // Cancel: a queued job at once (200); again is 409.
    let r = c.post("/v1/jobs/{id}/cancel", &[&id], None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(r.json["status"], "cancelled");
    assert_error(
        c.post("/v1/jobs/{id}/cancel", &[&id], None).await,
        409,
        "job_finished",
        Some("id"),
    )
    .await;
    let r = c.get("/v1/jobs/{id}/energy", &[&id], "").await;
    assert_eq!(
        r.json["next_from_step"],
        Value::Null,
        "a finished job's series is complete"
    );

    // Routes and methods that do not exist.
    let r = c.get("/v1/nothing", &[], "").await;
    assert_eq!((r.status, r.code()), (404, "route_not_found"), "{}", r.text);
    let r = c.call("DELETE", "/v1/jobs", &[], "", None, &[]).await;
    assert_eq!(
        (r.status, r.code()),
        (405, "method_not_allowed"),
        "{}",
        r.text
    );

    assert_eq!(c.get("/healthz", &[], "").await.status, 200);
    server.shutdown();
}

async fn idempotency_key_returns_the_same_job_and_refuses_another_body(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let body = SLIDING_BLOCK.as_bytes().to_vec();
    let key = [("Idempotency-Key", "submit-7f3a")];
    let first = c
        .call("POST", "/v1/jobs", &[], "", Some(body.clone()), &key)
        .await;
    assert_eq!(first.status, 202, "{}", first.text);
    let retry = c
        .call("POST", "/v1/jobs", &[], "", Some(body.clone()), &key)
        .await;
    assert_eq!(retry.status, 200, "{}", retry.text);
    assert_eq!(retry.json["id"], first.json["id"]);
    assert_eq!(retry.headers["location"], first.headers["location"]);

    let other = scene_with(|v| v["label"] = "another".into());
    let r = c
        .call("POST", "/v1/jobs", &[], "", Some(other.into_bytes()), &key)
        .await;
    assert_error(r, 409, "idempotency_key_reused", Some("Idempotency-Key")).await;

    let long = "k".repeat(256);
    let r = c
        .call(
            "POST",
            "/v1/jobs",
            &[],
            "",
            Some(body.clone()),
            &[("Idempotency-Key", long.as_str())],
        )
        .await;
    assert_error(r, 400, "invalid_header", Some("Idempotency-Key")).await;

    // Without a key every submission is a new job.
    let a = c.submit(SLIDING_BLOCK).await;
    let b = c.submit(SLIDING_BLOCK).await;
    assert_ne!(a, b);
    let list = c.get("/v1/jobs", &[], "").await;
    assert_eq!(
        list.json["jobs"].as_array().unwrap().len(),
        3,
        "{}",
        list.text
    );
    server.shutdown();
}

async fn a_configured_token_guards_every_v1_route_but_not_healthz(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.api_token = Some("s3cret-token".to_string());
    let server = Server::start(cfg);
    let anonymous = Client::new(&server);
    let wrong = Client::new(&server).with_token("s3cret-tokem");
    let right = Client::new(&server).with_token("s3cret-token");

    for c in [&anonymous, &wrong] {
        let r = c.post("/v1/jobs", &[], Some(SLIDING_BLOCK)).await;
        assert_error(r, 401, "unauthorized", None).await;
        let r = c.get("/v1/jobs", &[], "").await;
        assert_eq!(r.status, 401);
        assert_eq!(r.headers["www-authenticate"], "Bearer");
        let r = c
            .get("/v1/jobs/{id}", &[&uuid::Uuid::now_v7().to_string()], "")
            .await;
        assert_eq!(r.status, 401, "no job lookups without the token");
    }
    assert_eq!(anonymous.get("/healthz", &[], "").await.status, 200);
    assert_eq!(anonymous.get("/openapi.yaml", &[], "").await.status, 200);
    let id = right.submit(SLIDING_BLOCK).await;
    assert_eq!(right.get("/v1/jobs/{id}", &[&id], "").await.status, 200);
    server.shutdown();
}

async fn job_list_filters_by_status_and_pages_with_a_cursor(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let mut ids = Vec::new();
    for _ in 0..7 {
        ids.push(c.submit(SLIDING_BLOCK).await);
    }
    assert_eq!(
        c.post("/v1/jobs/{id}/cancel", &[&ids[2]], None)
            .await
            .status,
        200
    );

    let mut seen = Vec::new();
    let mut query = "limit=3".to_string();
    loop {
        let page = c.get("/v1/jobs", &[], &query).await;
        assert_eq!(page.status, 200, "{}", page.text);
        let jobs = page.json["jobs"].as_array().unwrap();
        assert!(jobs.len() <= 3);
        seen.extend(jobs.iter().map(|j| j["id"].as_str().unwrap().to_string()));
        match page.json["next_cursor"].as_str() {
            Some(cur) => query = format!("limit=3&cursor={cur}"),
            None => break,
        }
    }
    let newest_first: Vec<String> = ids.iter().rev().cloned().collect();
    assert_eq!(seen, newest_first);

    let cancelled = c.get("/v1/jobs", &[], "status=cancelled").await;
    let got: Vec<&str> = cancelled.json["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(got, vec![ids[2].as_str()]);
    let both = c
        .get("/v1/jobs", &[], "status=queued,cancelled&limit=100")
        .await;
    assert_eq!(both.json["jobs"].as_array().unwrap().len(), 7);
    let queued = c.get("/v1/jobs", &[], "status=queued").await;
    assert_eq!(queued.json["jobs"].as_array().unwrap().len(), 6);
    server.shutdown();
}

#[tokio::test]
async fn a_second_server_on_the_same_database_is_refused() {
    let db = TestDb::sqlite();
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg.clone());
    let err = match slopedem::start(cfg.clone()).await {
        Ok(_) => panic!("a second server started on the same file"),
        Err(e) => format!("{e:#}"),
    };
    assert!(err.contains("in use by another slopedem server"), "{err}");
    server.shutdown();
    // Once the first has stopped, the file is free again.
    Server::start(cfg).shutdown();
}

crate::both_stores!(
    bad_bodies_are_400_422_413_with_the_json_path,
    unknown_jobs_bad_parameters_and_wrong_states,
    idempotency_key_returns_the_same_job_and_refuses_another_body,
    a_configured_token_guards_every_v1_route_but_not_healthz,
    job_list_filters_by_status_and_pages_with_a_cursor,
);
