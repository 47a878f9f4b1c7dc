//! HTTP hygiene (issue 19, items 6, 8 and 13): every rejection in the error shape, hyper's own
//! included; 415 for a body that is not JSON; the token asked for before routing; header,
//! body and idle timeouts; the connection limit; the submission limit.
//! Raw TCP to 127.0.0.1 servers started here, every wait bounded.

use super::harness::{config, spec, Client, Server, StoreKind, TestDb, SLIDING_BLOCK};
use serde_json::Value;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// Sends `request` as is and reads the answer until the server closes the connection, the
/// response is complete (by Content-Length) or `timeout` passes. Returns (status, head, body).
fn raw(addr: SocketAddr, request: &[u8], timeout: Duration) -> (u16, String, String) {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(timeout)).unwrap();
    // The server may answer (and close) before it has read everything: ignore write errors.
    let _ = s.write_all(request);
    read_response(&mut s, timeout)
}

fn read_response(s: &mut TcpStream, timeout: Duration) -> (u16, String, String) {
    let t0 = Instant::now();
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        if let Some(end) = find(&buf, b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&buf[..end]).to_string();
            let len = head
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length")
                        .then(|| v.trim().parse::<usize>().ok())?
                })
                .unwrap_or(0);
            if buf.len() >= end + 4 + len {
                let status = head
                    .split(' ')
                    .nth(1)
                    .and_then(|c| c.parse().ok())
                    .unwrap_or(0);
                let body = String::from_utf8_lossy(&buf[end + 4..end + 4 + len]).to_string();
                return (status, head, body);
            }
        }
        assert!(
            t0.elapsed() < timeout,
            "no complete response in {timeout:?}: {buf:?}"
        );
        match s.read(&mut chunk) {
            Ok(0) => return (0, String::from_utf8_lossy(&buf).to_string(), String::new()),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) => panic!("reading the response: {e} after {:?}", t0.elapsed()),
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Asserts an `Error` document with this code.
fn assert_shaped(status: u16, body: &str, want_status: u16, code: &str) {
    assert_eq!(status, want_status, "{body}");
    spec().check_error(body);
    let v: Value = serde_json::from_str(body).unwrap();
    assert_eq!(v["error"]["code"], code, "{body}");
}

/// True once the server has closed the connection (read gives 0) within `within`.
fn closed_within(s: &mut TcpStream, within: Duration) -> bool {
    s.set_read_timeout(Some(within)).unwrap();
    let mut b = [0u8; 1024];
    loop {
        match s.read(&mut b) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return true,
            Err(_) => return false,
        }
    }
}

fn hypers_own_rejections_come_in_the_error_shape(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let t = Duration::from_secs(10);

    // Too many headers: 431 from hyper itself, before any route.
    let mut many = String::from("GET /healthz HTTP/1.1\r\nHost: x\r\n");
    for i in 0..150 {
        many.push_str(&format!("X-H{i}: v\r\n"));
    }
    many.push_str("\r\n");
    let (st, _, body) = raw(server.addr, many.as_bytes(), t);
    assert_shaped(st, &body, 431, "headers_too_large");

    // A head larger than hyper's buffer.
    let big = format!(
        "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: {}\r\n\r\n",
        "a".repeat(100 * 1024)
    );
    let (st, _, body) = raw(server.addr, big.as_bytes(), t);
    assert_shaped(st, &body, 431, "headers_too_large");

    // Bad header syntax: 400.
    let (st, _, body) = raw(
        server.addr,
        b"GET /healthz HTTP/1.1\r\nHost: x\r\nBad Header: v\r\n\r\n",
        t,
    );
    assert_shaped(st, &body, 400, "malformed_request");

    // A long URI: 414 from the service's own limit.
    let long = format!(
        "GET /v1/jobs?cursor={} HTTP/1.1\r\nHost: x\r\n\r\n",
        "c".repeat(20 * 1024)
    );
    let (st, _, body) = raw(server.addr, long.as_bytes(), t);
    assert_shaped(st, &body, 414, "uri_too_long");

    // The server is still fine.
    let (st, _, _) = raw(
        server.addr,
        b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
        t,
    );
    assert_eq!(st, 200);
    server.shutdown();
}

async fn a_body_that_is_not_json_is_415_and_a_missing_content_type_is_accepted(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let addr = server.addr;
    let body = SLIDING_BLOCK.to_string();
    let (st, head, text) = tokio::task::spawn_blocking(move || {
        let req = |ct: Option<&str>| {
            let ct = ct.map_or(String::new(), |c| format!("Content-Type: {c}\r\n"));
            format!(
                "POST /v1/jobs HTTP/1.1\r\nHost: x\r\n{ct}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
                body.len()
            )
        };
        let t = Duration::from_secs(10);
        for ct in ["text/plain", "application/x-www-form-urlencoded", "application/xml"] {
            let (st, _, text) = raw(addr, req(Some(ct)).as_bytes(), t);
            assert_shaped(st, &text, 415, "unsupported_media_type");
            let v: Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["error"]["path"], "Content-Type", "{text}");
        }
        for ct in ["application/json; charset=utf-8", "Application/JSON"] {
            let (st, _, text) = raw(addr, req(Some(ct)).as_bytes(), t);
            assert_eq!(st, 202, "{ct}: {text}");
        }
        raw(addr, req(None).as_bytes(), t)
    })
    .await
    .unwrap();
    assert_eq!(
        st, 202,
        "no Content-Type (curl --data-binary without -H): {head} {text}"
    );
    let c = Client::new(&server);
    let list = c.get("/v1/jobs", &[], "").await;
    assert_eq!(
        list.json["jobs"].as_array().unwrap().len(),
        3,
        "{}",
        list.text
    );
    server.shutdown();
}

async fn unknown_v1_routes_and_wrong_methods_ask_for_the_token_first(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.api_token = Some("tok-19".to_string());
    let server = Server::start(cfg);
    let anonymous = Client::new(&server);
    let right = Client::new(&server).with_token("tok-19");
    for (method, path) in [
        ("GET", "/v1/nothing"),
        ("GET", "/v1"),
        ("DELETE", "/v1/jobs"),
        ("PUT", "/v1/jobs/x/cancel"),
    ] {
        let r = anonymous.call(method, path, &[], "", None, &[]).await;
        assert_eq!(
            (r.status, r.code()),
            (401, "unauthorized"),
            "{method} {path}: {}",
            r.text
        );
        let r = right.call(method, path, &[], "", None, &[]).await;
        assert!(
            matches!(
                (r.status, r.code()),
                (404, "route_not_found") | (405, "method_not_allowed")
            ),
            "{method} {path} with the token: {}",
            r.text
        );
    }
    // Outside /v1 no token is asked for, and unknown routes are plain 404s.
    let r = anonymous.get("/nothing", &[], "").await;
    assert_eq!((r.status, r.code()), (404, "route_not_found"), "{}", r.text);
    assert_eq!(anonymous.get("/healthz", &[], "").await.status, 200);
    server.shutdown();
}

fn slow_heads_idle_connections_and_trickled_bodies_are_cut_off(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.header_read_timeout = Duration::from_millis(600);
    cfg.idle_timeout = Duration::from_millis(900);
    cfg.body_timeout = Duration::from_millis(800);
    let server = Server::start(cfg);

    // A head that never ends is dropped after the header-read timeout.
    let mut s = TcpStream::connect(server.addr).unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        .unwrap();
    let t0 = Instant::now();
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "partial head kept open"
    );
    assert!(t0.elapsed() < Duration::from_secs(3), "{:?}", t0.elapsed());

    // A connection that sends nothing is closed too.
    let mut s = TcpStream::connect(server.addr).unwrap();
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "silent connection kept open"
    );

    // A keep-alive connection after its request is closed once idle.
    let mut s = TcpStream::connect(server.addr).unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .unwrap();
    let (st, _, _) = read_response(&mut s, Duration::from_secs(5));
    assert_eq!(st, 200);
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "idle keep-alive kept open"
    );

    // A body trickled byte by byte is cut off at the body timeout with 408.
    let mut s = TcpStream::connect(server.addr).unwrap();
    s.write_all(
        format!(
            "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            SLIDING_BLOCK.len()
        )
        .as_bytes(),
    )
    .unwrap();
    let t0 = Instant::now();
    let mut answered = None;
    for b in SLIDING_BLOCK.as_bytes() {
        if s.write_all(&[*b]).is_err() || t0.elapsed() > Duration::from_secs(4) {
            break;
        }
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
        let mut peek = [0u8; 1];
        if let Ok(n) = s.peek(&mut peek) {
            if n > 0 {
                answered = Some(t0.elapsed());
                break;
            }
        }
    }
    assert!(answered.is_some(), "a trickled body got no answer in 4 s");
    let (st, _, body) = read_response(&mut s, Duration::from_secs(5));
    assert_shaped(st, &body, 408, "body_timeout");
    server.shutdown();
}

fn connections_over_the_limit_get_503_in_the_error_shape(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.max_connections = 4;
    let server = Server::start(cfg);
    let held: Vec<TcpStream> = (0..4)
        .map(|_| {
            let mut s = TcpStream::connect(server.addr).unwrap();
            // A request on each makes sure the server has accepted it.
            s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
                .unwrap();
            assert_eq!(read_response(&mut s, Duration::from_secs(5)).0, 200);
            s
        })
        .collect();
    let (st, _, body) = raw(
        server.addr,
        b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n",
        Duration::from_secs(5),
    );
    assert_shaped(st, &body, 503, "too_many_connections");
    drop(held);
    // Once they are closed, new connections are served again.
    let t0 = Instant::now();
    loop {
        let (st, _, _) = raw(
            server.addr,
            b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
            Duration::from_secs(5),
        );
        if st == 200 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "still refused: {st}");
        std::thread::sleep(Duration::from_millis(50));
    }
    server.shutdown();
}

async fn long_labels_and_ids_are_422_and_trailing_data_is_400(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let patch = |f: &dyn Fn(&mut Value)| {
        let mut v: Value = serde_json::from_str(SLIDING_BLOCK).unwrap();
        f(&mut v);
        v.to_string()
    };
    let long_label = patch(&|v| v["label"] = "L".repeat(1025).into());
    let r = c.post("/v1/jobs", &[], Some(&long_label)).await;
    assert_eq!(
        (r.status, r.code(), r.path()),
        (422, "invalid_scene", Some("label")),
        "{}",
        r.text
    );
    let ok_label = patch(&|v| v["label"] = "L".repeat(1024).into());
    assert_eq!(c.post("/v1/jobs", &[], Some(&ok_label)).await.status, 202);
    let long_id = patch(&|v| {
        let id = "b".repeat(257);
        v["blocks"][1]["id"] = id.clone().into();
        v["contacts"]["pairs"] = Value::Array(vec![]);
    });
    let r = c.post("/v1/jobs", &[], Some(&long_id)).await;
    assert_eq!(
        (r.status, r.code(), r.path()),
        (422, "invalid_scene", Some("blocks[1].id")),
        "{}",
        r.text
    );
    let long_material = patch(&|v| {
        let name = "m".repeat(300);
        let rock = v["materials"]["rock"].clone();
        v["materials"][name.as_str()] = rock;
    });
    let r = c.post("/v1/jobs", &[], Some(&long_material)).await;
    assert_eq!((r.status, r.code()), (422, "invalid_scene"), "{}", r.text);
    assert!(r.path().unwrap().starts_with("materials.mmm"), "{}", r.text);

    // Trailing data after the document is malformed JSON, and nothing is stored.
    for tail in [" xyz", "{}", " 1", "]"] {
        let body = format!("{SLIDING_BLOCK}{tail}");
        let r = c.post("/v1/jobs", &[], Some(&body)).await;
        assert_eq!(
            (r.status, r.code()),
            (400, "malformed_json"),
            "{tail:?}: {}",
            r.text
        );
    }
    let padded = format!("{SLIDING_BLOCK} \n\t ");
    assert_eq!(
        c.post("/v1/jobs", &[], Some(&padded)).await.status,
        202,
        "whitespace is fine"
    );
    let list = c.get("/v1/jobs", &[], "limit=10").await;
    assert_eq!(
        list.json["jobs"].as_array().unwrap().len(),
        2,
        "{}",
        list.text
    );
    server.shutdown();
}

fn submissions_over_the_concurrency_limit_wait_then_get_503(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.max_concurrent_submits = 1;
    cfg.submit_queue_wait = Duration::from_millis(300);
    let server = Server::start(cfg);
    let head = format!(
        "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        SLIDING_BLOCK.len()
    );
    // One submission holds the only slot while its body is on its way.
    let mut slow = TcpStream::connect(server.addr).unwrap();
    slow.write_all(head.as_bytes()).unwrap();
    slow.write_all(&SLIDING_BLOCK.as_bytes()[..10]).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let full = format!("{head}{SLIDING_BLOCK}");
    let (st, h, body) = raw(server.addr, full.as_bytes(), Duration::from_secs(5));
    assert_shaped(st, &body, 503, "too_many_submissions");
    assert!(h.to_ascii_lowercase().contains("retry-after: 1"), "{h}");
    // The held one completes normally once its body arrives.
    slow.write_all(&SLIDING_BLOCK.as_bytes()[10..]).unwrap();
    let (st, _, body) = read_response(&mut slow, Duration::from_secs(5));
    assert_eq!(st, 202, "{body}");
    let (st, _, body) = raw(server.addr, full.as_bytes(), Duration::from_secs(5));
    assert_eq!(st, 202, "{body}");
    server.shutdown();
}

/// `/slides` of a job not done lists the scene's blocks from the ids stored at submit, not
/// by parsing the stored scene again (issue 19, item 3): with the stored scene text replaced,
/// the list is unchanged. A job stored before the ids were kept (NULL) still gets them, from
/// an ids-only parse on a blocking thread.
async fn slides_of_a_queued_job_do_not_reparse_the_stored_scene(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let id = c.submit(SLIDING_BLOCK).await;
    let ids = |r: &super::harness::Reply| -> Vec<String> {
        r.json["blocks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["id"].as_str().unwrap().to_string())
            .collect()
    };
    let before = ids(&c.get("/v1/jobs/{id}/slides", &[&id], "step=0").await);
    assert_eq!(before, ["base", "b1"]);

    execute_on(
        &db,
        "UPDATE jobs SET scene = '{\"blocks\": [{\"id\": \"from-the-scene\"}]}' WHERE id = $1",
        &id,
    )
    .await;
    let r = c.get("/v1/jobs/{id}/slides", &[&id], "step=0").await;
    assert_eq!(ids(&r), before, "the stored ids are used: {}", r.text);

    execute_on(&db, "UPDATE jobs SET block_ids = NULL WHERE id = $1", &id).await;
    let r = c.get("/v1/jobs/{id}/slides", &[&id], "step=0").await;
    assert_eq!(
        ids(&r),
        ["from-the-scene"],
        "legacy rows fall back to the scene: {}",
        r.text
    );
    server.shutdown();
}

/// Runs `sql`, whose one parameter `$1` is the job id, on the test database directly.
async fn execute_on(db: &TestDb, sql: &str, id: &str) {
    match db.kind {
        StoreKind::Sqlite => {
            let url = format!("sqlite://{}", db.path.display());
            let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
            let sql = sql.replace("$1", "?1");
            sqlx::query(sqlx::AssertSqlSafe(sql))
                .bind(id)
                .execute(&pool)
                .await
                .unwrap();
            pool.close().await;
        }
        StoreKind::Postgres => {
            let pool = sqlx::PgPool::connect(db.url()).await.unwrap();
            let sql = sql.replace("$1", "$1::uuid");
            sqlx::query(sqlx::AssertSqlSafe(sql))
                .bind(id)
                .execute(&pool)
                .await
                .unwrap();
            pool.close().await;
        }
    }
}

crate::both_stores!(
    a_body_that_is_not_json_is_415_and_a_missing_content_type_is_accepted,
    unknown_v1_routes_and_wrong_methods_ask_for_the_token_first,
    long_labels_and_ids_are_422_and_trailing_data_is_400,
    slides_of_a_queued_job_do_not_reparse_the_stored_scene,
);

crate::both_stores_blocking!(
    hypers_own_rejections_come_in_the_error_shape,
    slow_heads_idle_connections_and_trickled_bodies_are_cut_off,
    connections_over_the_limit_get_503_in_the_error_shape,
    submissions_over_the_concurrency_limit_wait_then_get_503,
);
