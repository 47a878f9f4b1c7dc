//! The browser view (issue 16) in a real browser: Debian's headless Chromium driven over
//! WebDriver (chromedriver, `fantoccini`) against a live server with `--api-token`. The test
//! fails, never skips, when chromium or chromedriver is missing (`.ci/run` installs them).
//!
//! `SLOPEDEM_SCREENSHOTS=1 cargo test --release --test it -- service::browser` also writes
//! docs/screenshots/*.png; `slope_first_draw` (ignored) measures the time to first draw of a
//! generated slope (`SLOPEDEM_DRAW_BLOCKS`, default 10000).

use super::harness::{config, Client, Server, TestDb};
use fantoccini::{ClientBuilder, Locator};
use serde_json::{json, Value};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const TOKEN: &str = "browser-test-token";

/// chromedriver on a free port, ended when dropped.
struct Driver {
    child: Child,
    url: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_driver() -> Driver {
    for path in [CHROMIUM, CHROMEDRIVER] {
        assert!(
            std::path::Path::new(path).exists(),
            "{path} is missing: install Debian's chromium and chromium-driver (apt-get install -y chromium chromium-driver; .ci/run does)"
        );
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("free port")
        .port();
    let child = Command::new(CHROMEDRIVER)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver starts");
    let url = format!("http://127.0.0.1:{port}");
    let deadline = Instant::now() + Duration::from_secs(90);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "chromedriver did not listen");
        std::thread::sleep(Duration::from_millis(50));
    }
    Driver { child, url }
}

async fn browser(driver: &Driver, width: u32, height: u32) -> fantoccini::Client {
    let args = [
        "--headless=new".to_string(),
        "--no-sandbox".into(),
        "--disable-dev-shm-usage".into(),
        "--use-angle=swiftshader".into(),
        "--enable-unsafe-swiftshader".into(),
        "--hide-scrollbars".into(),
        format!("--window-size={width},{height}"),
    ];
    let caps = json!({"goog:chromeOptions": {"binary": CHROMIUM, "args": args}});
    let caps = caps.as_object().expect("object").clone();
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    ClientBuilder::new(connector)
        .capabilities(caps)
        .connect(&driver.url)
        .await
        .expect("a WebDriver session in headless chromium")
}

/// Evaluates `expr` in the page until it is truthy; returns its value.
async fn wait_js(b: &fantoccini::Client, expr: &str, timeout: Duration) -> Value {
    let deadline = Instant::now() + timeout;
    let script = format!("try {{ return ({expr}); }} catch (e) {{ return null; }}");
    loop {
        let v = b.execute(&script, vec![]).await.expect("script runs");
        let truthy =
            !matches!(&v, Value::Null | Value::Bool(false)) && v != json!(0) && v != json!("");
        if truthy {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {expr}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Distinct colours on the 3D canvas (a blank canvas has one).
const CANVAS_COLOURS: &str = "(() => { const c = document.querySelector('#view3d canvas'); if (!c) return 0;
  const t = document.createElement('canvas'); t.width = c.width; t.height = c.height;
  const g = t.getContext('2d'); g.drawImage(c, 0, 0); const d = g.getImageData(0, 0, t.width, t.height).data;
  const s = new Set(); for (let i = 0; i < d.length; i += 4 * 7) s.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
  return s.size; })()";

/// Time of one more frame of the 3D view from another angle, ms (waited for with a one-pixel
/// read; the orbit's change event draws it).
const FRAME_MS: &str = "(() => { const v = window.slopedemView; const gl = v.renderer.getContext();
  const px = new Uint8Array(4); const t = performance.now();
  v.camera.position.applyAxisAngle(v.camera.up, 0.1); v.controls.update();
  gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  return performance.now() - t; })()";

/// Every resource the page loaded, and whether all are on the service's own origin.
const FOREIGN: &str = "performance.getEntriesByType('resource').map(e => e.name).filter(n => !n.startsWith(location.origin + '/'))";

fn screenshots() -> Option<std::path::PathBuf> {
    std::env::var_os("SLOPEDEM_SCREENSHOTS")?;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/screenshots");
    std::fs::create_dir_all(&dir).expect("docs/screenshots");
    Some(dir)
}

async fn shoot(b: &fantoccini::Client, name: &str) {
    if let Some(dir) = screenshots() {
        let png = b.screenshot().await.expect("screenshot");
        std::fs::write(dir.join(name), png).expect("write screenshot");
    }
}

async fn submit_and_wait(api: &Client, scene: &str) -> String {
    let id = api.submit(scene).await;
    let job = api.wait_finished(&id, Duration::from_secs(300)).await;
    assert_eq!(job["status"], "done", "{job}");
    id
}

fn example(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/examples/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("example")
}

#[tokio::test]
async fn the_browser_view_lists_submits_draws_and_picks() {
    let db = TestDb::sqlite();
    let mut cfg = config(&db.path);
    cfg.api_token = Some(TOKEN.into());
    let server = Server::start(cfg);
    let api = Client::new(&server).with_token(TOKEN);
    let slope = submit_and_wait(&api, &example("planar-slope")).await;
    let fos = submit_and_wait(&api, &example("wedge-slope")).await;
    let driver = start_driver();
    let b = browser(&driver, 1400, 1000).await;
    let base = server.url();

    // Home: the page asks for the token, then lists both jobs.
    b.goto(&format!("{base}/")).await.expect("home");
    wait_js(
        &b,
        "document.querySelector('#token-dialog').open",
        Duration::from_secs(90),
    )
    .await;
    b.find(Locator::Css("#token-input"))
        .await
        .expect("token input")
        .send_keys(TOKEN)
        .await
        .expect("type token");
    b.find(Locator::Css("#token-save"))
        .await
        .expect("save")
        .click()
        .await
        .expect("save");
    for id in [&slope, &fos] {
        wait_js(
            &b,
            &format!(
                "document.querySelector('tr[data-id=\"{id}\"] .badge').textContent === 'done'"
            ),
            Duration::from_secs(90),
        )
        .await;
    }

    // Submit: a scene with a bad duration shows the 422 error's path.
    let dir = tempfile::tempdir().expect("temp dir");
    let mut bad: Value = serde_json::from_str(&example("sliding-block")).expect("json");
    bad["control"]["duration"] = json!(-1.0);
    let bad_path = dir.path().join("bad-scene.json");
    std::fs::write(&bad_path, bad.to_string()).expect("write");
    b.find(Locator::Css("#file"))
        .await
        .expect("file input")
        .send_keys(bad_path.to_str().expect("utf-8"))
        .await
        .expect("choose file");
    let path = wait_js(
        &b,
        "document.querySelector('#submit-result .error-path').textContent",
        Duration::from_secs(90),
    )
    .await;
    assert_eq!(path, "control.duration");
    shoot(&b, "home.png").await;
    let foreign = b
        .execute(&format!("return {FOREIGN}"), vec![])
        .await
        .expect("entries");
    assert_eq!(
        foreign,
        json!([]),
        "the home page loaded something from elsewhere"
    );

    // A slope job: charts, a drawn 3D view, a picked block.
    b.goto(&format!("{base}/jobs/{slope}"))
        .await
        .expect("job page");
    wait_js(&b, "window.slopedemFirstDraw", Duration::from_secs(180)).await;
    let lines = wait_js(
        &b,
        "document.querySelectorAll('#energy-chart svg path[stroke]').length",
        Duration::from_secs(90),
    )
    .await;
    assert!(
        lines.as_u64().unwrap_or(0) >= 1,
        "energy chart has no series: {lines}"
    );
    wait_js(
        &b,
        "document.querySelectorAll('#slides-chart svg path[stroke]').length",
        Duration::from_secs(90),
    )
    .await;
    wait_js(
        &b,
        "document.querySelector('#stereonet svg')",
        Duration::from_secs(90),
    )
    .await;
    let colours = wait_js(&b, CANVAS_COLOURS, Duration::from_secs(90)).await;
    assert!(
        colours.as_u64().unwrap_or(0) > 20,
        "the 3D canvas looks blank: {colours} colours"
    );
    let ids: Value = api.get("/v1/jobs/{id}/blocks", &[&slope], "").await.json["blocks"]
        .as_array()
        .expect("blocks")
        .iter()
        .map(|b| b["id"].clone())
        .collect();
    b.find(Locator::Css("#view3d canvas"))
        .await
        .expect("canvas")
        .click()
        .await
        .expect("click");
    let picked = wait_js(
        &b,
        "document.querySelector('#picked-id').textContent",
        Duration::from_secs(90),
    )
    .await;
    assert!(
        ids.as_array().expect("ids").contains(&picked),
        "picked {picked}, not one of {ids}"
    );
    b.set_window_size(1400, 1900).await.expect("resize");
    wait_js(
        &b,
        "new Promise(r => setTimeout(() => r(true), 500))",
        Duration::from_secs(5),
    )
    .await;
    shoot(&b, "slope-job.png").await;
    let foreign = b
        .execute(&format!("return {FOREIGN}"), vec![])
        .await
        .expect("entries");
    assert_eq!(
        foreign,
        json!([]),
        "the job page loaded something from elsewhere"
    );

    // A factor-of-safety job: one marker per trial.
    let trials = api.get("/v1/jobs/{id}/summary", &[&fos], "").await.json["fos"]["trials"]
        .as_array()
        .expect("trials")
        .len();
    b.set_window_size(1400, 2500).await.expect("resize");
    b.goto(&format!("{base}/jobs/{fos}"))
        .await
        .expect("fos page");
    wait_js(&b, "window.slopedemFirstDraw", Duration::from_secs(180)).await;
    let markers = wait_js(
        &b,
        "document.querySelectorAll('#fos-chart svg circle').length",
        Duration::from_secs(90),
    )
    .await;
    assert_eq!(
        markers.as_u64(),
        Some(trials as u64),
        "one marker per trial"
    );
    let colours = wait_js(&b, CANVAS_COLOURS, Duration::from_secs(90)).await;
    assert!(
        colours.as_u64().unwrap_or(0) > 20,
        "the 3D canvas looks blank: {colours} colours"
    );
    wait_js(
        &b,
        "new Promise(r => setTimeout(() => r(true), 500))",
        Duration::from_secs(5),
    )
    .await;
    shoot(&b, "fos-job.png").await;

    b.close().await.expect("close the browser");
    server.shutdown();
}

/// The job page of a scene with `control.history: {"blocks": "all"}`: the step slider appears,
/// a step shows that frame's poses, and a picked block charts its whole history.
#[tokio::test]
async fn the_job_page_steps_through_frames_and_charts_a_block_history() {
    let db = TestDb::sqlite();
    let server = Server::start(config(&db.path));
    let api = Client::new(&server);
    let mut scene: Value = serde_json::from_str(&example("sliding-block")).expect("json");
    scene["control"]["history"] = json!({"blocks": "all", "every": 50});
    let id = submit_and_wait(&api, &scene.to_string()).await;
    let driver = start_driver();
    let b = browser(&driver, 1400, 1200).await;
    b.goto(&format!("{}/jobs/{id}", server.url()))
        .await
        .expect("job page");
    wait_js(&b, "window.slopedemFirstDraw", Duration::from_secs(180)).await;
    wait_js(
        &b,
        "!document.querySelector('#frames-box').hidden",
        Duration::from_secs(90),
    )
    .await;
    b.execute(
        "const s = document.querySelector('#step-slider'); s.value = '1000'; s.dispatchEvent(new Event('change')); return true;",
        vec![],
    )
    .await
    .expect("move the slider");
    wait_js(
        &b,
        "window.slopedemFrameStep === 1000",
        Duration::from_secs(90),
    )
    .await;
    let frame = api
        .get("/v1/jobs/{id}/frames", &[&id], "step=1000")
        .await
        .json;
    assert_eq!(frame["blocks"][1]["id"], "b1");
    let want: Vec<f32> = frame["blocks"][1]["displacement"]
        .as_array()
        .expect("displacement")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect();
    assert!(want[0] > 0.01, "b1 has slid by step 1000: {want:?}");
    let shown = b
        .execute(
            "return Array.from(window.slopedemView.poses.slice(10, 13));",
            vec![],
        )
        .await
        .expect("poses");
    let shown: Vec<f32> = shown
        .as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect();
    assert_eq!(shown, want, "the view shows the frame's pose of b1");

    // Pick b1: its history chart lists every stored record.
    let records = api
        .get("/v1/jobs/{id}/history", &[&id], "block=b1&limit=100000")
        .await
        .json["records"]
        .as_array()
        .expect("records")
        .len();
    b.execute("window.slopedemPick(1); return true;", vec![])
        .await
        .expect("pick");
    let title = wait_js(
        &b,
        "document.querySelector('#history-chart svg') && document.querySelector('#history-chart').textContent",
        Duration::from_secs(90),
    )
    .await;
    assert!(
        title
            .as_str()
            .unwrap_or("")
            .contains(&format!("({records} records)")),
        "{title}"
    );
    wait_js(
        &b,
        "document.querySelector('#dl-history')",
        Duration::from_secs(30),
    )
    .await;
    shoot(&b, "history-job.png").await;
    b.close().await.expect("close the browser");
    server.shutdown();
}

/// The job list: "More jobs" follows the cursor past the first 50, a queued job's Cancel
/// button cancels it, and the status filter shows only the jobs of that status.
#[tokio::test]
async fn the_job_list_pages_cancels_and_filters() {
    let db = TestDb::sqlite();
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let api = Client::new(&server);
    let scene = example("sliding-block");
    let mut ids = Vec::new();
    for _ in 0..53 {
        ids.push(api.submit(&scene).await);
    }
    let driver = start_driver();
    let b = browser(&driver, 1400, 1000).await;
    b.goto(&format!("{}/", server.url())).await.expect("home");
    let rows = "document.querySelectorAll('#jobs tbody tr[data-id]').length";
    wait_js(&b, &format!("{rows} === 50"), Duration::from_secs(90)).await;
    b.find(Locator::Css("#more"))
        .await
        .expect("More jobs")
        .click()
        .await
        .expect("click More jobs");
    wait_js(&b, &format!("{rows} === 53"), Duration::from_secs(90)).await;
    wait_js(
        &b,
        "document.querySelector('#more').hidden",
        Duration::from_secs(30),
    )
    .await;

    // Newest first: the first row is the last job submitted.
    let newest = ids.last().expect("a job").clone();
    b.find(Locator::Css(&format!(
        "tr[data-id=\"{newest}\"] button.cancel"
    )))
    .await
    .expect("its Cancel button")
    .click()
    .await
    .expect("cancel");
    wait_js(
        &b,
        &format!(
            "document.querySelector('tr[data-id=\"{newest}\"] .badge').textContent === 'cancelled'"
        ),
        Duration::from_secs(90),
    )
    .await;
    assert_eq!(
        api.get("/v1/jobs/{id}", &[&newest], "").await.json["status"],
        "cancelled"
    );

    b.execute(
        "const s = document.querySelector('#status-filter'); s.value = 'cancelled'; s.dispatchEvent(new Event('change')); return true;",
        vec![],
    )
    .await
    .expect("filter");
    wait_js(&b, &format!("{rows} === 1"), Duration::from_secs(90)).await;
    let only = b
        .execute(
            "return document.querySelector('#jobs tbody tr[data-id]').dataset.id;",
            vec![],
        )
        .await
        .expect("row");
    assert_eq!(only, json!(newest));
    b.close().await.expect("close the browser");
    server.shutdown();
}

/// Time to first draw of a generated slope of about `SLOPEDEM_DRAW_BLOCKS` blocks (default
/// 10,000), run for a few steps: from the page's start (performance.now() = 0) to the first
/// frame rendered with its poses. Prints JSON.
#[tokio::test]
#[ignore = "a measurement: run it with --ignored"]
async fn slope_first_draw() {
    let target: f64 = std::env::var("SLOPEDEM_DRAW_BLOCKS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1e4);
    let spacing = slopedem_bench::slope::SPACING_FOR_10K * (1e4 / target).cbrt();
    let mut scene = slopedem_bench::slope::slope_document(spacing);
    scene["control"] =
        json!({"duration": 1.0, "max_steps": 20, "record_every": 5, "initial": "at_rest"});
    let db = TestDb::sqlite();
    let mut cfg = config(&db.path);
    cfg.threads = None;
    cfg.max_body_bytes = 512 << 20;
    let server = Server::start(cfg);
    let api = Client::new(&server);
    let t = Instant::now();
    let id = submit_and_wait(&api, &scene.to_string()).await;
    let solve = t.elapsed().as_secs_f64();
    let driver = start_driver();
    let b = browser(&driver, 1400, 1000).await;
    // A software-rendered frame of 10^5 blocks can take longer than the 30 s default.
    let long = Some(Duration::from_secs(600));
    b.update_timeouts(fantoccini::wd::TimeoutConfiguration::new(long, long, None))
        .await
        .expect("timeouts");
    b.goto(&format!("{}/jobs/{id}", server.url()))
        .await
        .expect("job page");
    let draw = wait_js(&b, "window.slopedemFirstDraw", Duration::from_secs(600)).await;
    let colours = wait_js(&b, CANVAS_COLOURS, Duration::from_secs(60)).await;
    let frame_ms = wait_js(&b, FRAME_MS, Duration::from_secs(120)).await;
    println!(
        "{}",
        json!({"target_blocks": target, "blocks": draw["blocks"], "first_draw_ms": draw["ms"],
               "phases_ms": draw, "frame_ms": frame_ms, "canvas_colours": colours,
               "submit_to_done_s": solve, "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)})
    );
    b.close().await.expect("close");
    server.shutdown();
}
