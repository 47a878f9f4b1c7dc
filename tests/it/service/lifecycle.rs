//! The whole life of a job with the sliding block: submit, poll, read every result route, and
//! compare with the solver run in-process (bit for bit) and with the analytic ½·a·t².

use super::harness::{
    config, in_process, Client, Server, TestDb, SLIDING_BLOCK, SLIDING_BLOCK_EXPECT,
};
use serde_json::Value;
use slopedem_solver::analysis::{run, RunOptions};
use slopedem_solver::result::{EnergyRecord, ResultDoc};
use std::time::Duration;

fn bits(v: &Value) -> Vec<u64> {
    v.as_array()
        .expect("vector")
        .iter()
        .map(|x| x.as_f64().expect("number").to_bits())
        .collect()
}

fn records(v: &[Value]) -> Vec<EnergyRecord> {
    v.iter()
        .map(|r| serde_json::from_value(r.clone()).expect("energy record"))
        .collect()
}

async fn sliding_block_lifecycle_matches_the_in_process_run_bit_for_bit(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);

    let submitted = c.post("/v1/jobs", &[], Some(SLIDING_BLOCK)).await;
    assert_eq!(submitted.status, 202, "{}", submitted.text);
    assert_eq!(submitted.json["status"], "queued");
    let id = submitted.json["id"].as_str().unwrap().to_string();
    assert_eq!(
        submitted.headers["location"],
        format!("/v1/jobs/{id}").as_str()
    );

    let job = c.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(job["status"], "done", "{job}");
    assert_eq!(job["attempts"], 1);
    assert!(job["started_at"].is_string() && job["finished_at"].is_string());

    let expected = in_process(SLIDING_BLOCK);
    assert_eq!(job["outcome"], expected.outcome.as_str());
    assert_eq!(
        job["progress"]["bracket"],
        Value::Null,
        "a dynamic run has no bracket"
    );
    assert_eq!(job["progress"]["step"], expected.steps);

    // The result document: the same numbers as the in-process run, bit for bit.
    let result = c.get("/v1/jobs/{id}/result", &[&id], "").await;
    assert_eq!(result.status, 200, "{}", result.text);
    let doc: ResultDoc = serde_json::from_str(&result.text).expect("a result document");
    assert_eq!(doc.steps, expected.steps);
    assert_eq!(doc.energy, expected.energy);
    assert_eq!(doc.blocks.len(), expected.blocks.len());

    // Blocks from their own table, bit for bit.
    let blocks = c.get("/v1/jobs/{id}/blocks", &[&id], "").await;
    assert_eq!(blocks.status, 200, "{}", blocks.text);
    let got = blocks.json["blocks"].as_array().unwrap();
    assert_eq!(got.len(), expected.blocks.len());
    for (g, e) in got.iter().zip(&expected.blocks) {
        assert_eq!(g["id"], e.id.as_str());
        assert_eq!(g["sliding"], e.sliding);
        assert_eq!(g["first_sliding_step"].as_u64(), e.first_sliding_step);
        for (field, want) in [
            ("displacement", e.displacement),
            ("rotation", e.rotation),
            ("velocity", e.velocity),
            ("angular_velocity", e.angular_velocity),
        ] {
            assert_eq!(
                bits(&g[field]),
                want.map(f64::to_bits).to_vec(),
                "{} {field}",
                e.id
            );
        }
    }

    // And within 1 % of ½·a·t² along the expected axis.
    let expect: Value = serde_json::from_str(SLIDING_BLOCK_EXPECT).unwrap();
    let b1 = got
        .iter()
        .find(|b| b["id"] == expect["block"])
        .expect("expected block");
    let axis = expect["axis"].as_u64().unwrap() as usize;
    let analytic = 0.5 * expect["accel"].as_f64().unwrap() * doc.time * doc.time;
    let moved = b1["displacement"][axis].as_f64().unwrap();
    assert!(
        (moved - analytic).abs() <= 0.01 * analytic.abs(),
        "displacement {moved} vs ½·a·t² = {analytic}"
    );
    assert_eq!(b1["sliding"], expect["sliding"]);

    // Energy: paged JSON, the whole series in order, equal to the in-process one.
    let paged = c.all_energy(&id, 37).await;
    assert_eq!(records(&paged), expected.energy);
    let ranged = c
        .get(
            "/v1/jobs/{id}/energy",
            &[&id],
            "from_step=100&to_step=200&limit=100000",
        )
        .await;
    let ranged = records(ranged.json["records"].as_array().unwrap());
    let want: Vec<_> = expected
        .energy
        .iter()
        .filter(|r| (100..=200).contains(&r.step))
        .copied()
        .collect();
    assert_eq!(ranged, want);

    // CSV by Accept and by format: a header row, then one record a line, same numbers.
    let csv = c
        .call(
            "GET",
            "/v1/jobs/{id}/energy",
            &[&id],
            "",
            None,
            &[("Accept", "text/csv")],
        )
        .await;
    assert_eq!(csv.status, 200);
    assert!(csv.headers["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/csv"));
    let lines: Vec<&str> = csv.text.lines().collect();
    assert_eq!(
        lines[0],
        "step,time,kinetic,kinetic_nonsliding,sliding_blocks"
    );
    assert_eq!(lines.len(), expected.energy.len() + 1);
    for (line, r) in lines[1..].iter().zip(&expected.energy) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 5, "{line}");
        assert_eq!(f[0].parse::<u64>().unwrap(), r.step);
        assert_eq!(
            f[1].parse::<f64>().unwrap().to_bits(),
            r.time.to_bits(),
            "{line}"
        );
        assert_eq!(
            f[2].parse::<f64>().unwrap().to_bits(),
            r.kinetic.to_bits(),
            "{line}"
        );
        assert_eq!(
            f[3].parse::<f64>().unwrap().to_bits(),
            r.kinetic_nonsliding.to_bits(),
            "{line}"
        );
        assert_eq!(f[4].parse::<u32>().unwrap(), r.sliding_blocks);
    }
    let csv2 = c.get("/v1/jobs/{id}/energy", &[&id], "format=csv").await;
    assert_eq!(csv2.text, csv.text);
    let page = c
        .get("/v1/jobs/{id}/energy", &[&id], "format=csv&limit=5")
        .await;
    assert_eq!(page.text.lines().count(), 6);
    assert_eq!(
        page.headers["x-next-from-step"].to_str().unwrap(),
        expected.energy[5].step.to_string()
    );

    // Slide flags rebuilt from the transitions agree with the result.
    let e1 = expected.blocks.iter().find(|b| b.id == "b1").unwrap();
    let first = e1.first_sliding_step.expect("b1 slides");
    for (step, sliding) in [
        (0, false),
        (first.saturating_sub(1), false),
        (first, true),
        (expected.steps, e1.sliding),
    ] {
        let r = c
            .get("/v1/jobs/{id}/slides", &[&id], &format!("step={step}"))
            .await;
        assert_eq!(r.status, 200, "{}", r.text);
        let b = r.json["blocks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|b| b["id"] == "b1")
            .unwrap()
            .clone();
        assert_eq!(b["sliding"], sliding, "b1 at step {step}: {}", r.text);
    }
    let last = c.get("/v1/jobs/{id}/slides", &[&id], "").await;
    assert_eq!(last.json["step"], expected.steps);
    assert_eq!(
        last.json["blocks"].as_array().unwrap().len(),
        expected.blocks.len()
    );

    // Summary: the document without its long arrays.
    let summary = c.get("/v1/jobs/{id}/summary", &[&id], "").await;
    assert_eq!(summary.status, 200);
    assert!(summary.json.get("energy").is_none() && summary.json.get("blocks").is_none());
    assert_eq!(summary.json["outcome"], expected.outcome.as_str());

    // The scene comes back byte for byte; the job is listed as done.
    let scene = c.get("/v1/jobs/{id}/scene", &[&id], "").await;
    assert_eq!(scene.text, SLIDING_BLOCK);
    let done = c.get("/v1/jobs", &[], "status=done").await;
    assert_eq!(done.json["jobs"][0]["id"], id.as_str());
    assert_eq!(
        c.post("/v1/jobs/{id}/cancel", &[&id], None).await.status,
        409
    );
    server.shutdown();
}

/// Collects what a run tells its observer, per trial.
#[derive(Default)]
struct Collect {
    energy: std::collections::BTreeMap<u32, Vec<EnergyRecord>>,
}

impl slopedem_solver::analysis::Observer for Collect {
    fn on_energy(&mut self, trial: u32, record: &EnergyRecord) {
        self.energy.entry(trial).or_default().push(*record);
    }
}

async fn a_factor_of_safety_job_stores_every_trial_and_the_report(db: TestDb) {
    // A cohesive slab on a 30° plane (the FoS physics test's scene), by strength reduction.
    let scene = crate::fos::cohesive_slab_fos_scene().0.to_string();
    let parsed = slopedem_solver::scene::parse_scene(&scene).expect("scene parses");
    let mut collect = Collect::default();
    let expected = run(
        parsed,
        &RunOptions {
            threads: Some(1),
            max_wall_seconds: None,
            stream_energy: false,
            max_history_records: None,
            interrupt: Default::default(),
        },
        &mut collect,
    )
    .expect("run");
    let want_fos = expected.fos.as_ref().expect("fos report");

    let server = Server::start(config(&db.path));
    let client = Client::new(&server);
    let id = client.submit(&scene).await;
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");
    let bracket = job["progress"]["bracket"]
        .as_array()
        .expect("the search's last bracket");
    assert!(bracket[0].as_f64() <= bracket[1].as_f64(), "{job}");

    let result = client.get("/v1/jobs/{id}/result", &[&id], "").await;
    let doc: ResultDoc = serde_json::from_str(&result.text).expect("a result document");
    let fos = doc.fos.as_ref().expect("fos in the stored result");
    assert_eq!(fos.factor.to_bits(), want_fos.factor.to_bits());
    assert_eq!(fos.trials.len(), want_fos.trials.len());
    // The document's energy, assembled from the store, is the shown trial's series, and its
    // blocks are the shown trial's final states (issue 19, item 1).
    assert!(!expected.energy.is_empty());
    assert_eq!(
        doc.energy, expected.energy,
        "shown trial {}",
        fos.shown_trial
    );
    assert_eq!(doc.blocks, expected.blocks);
    let summary = client.get("/v1/jobs/{id}/summary", &[&id], "").await;
    assert_eq!(
        summary.json["fos"]["factor"].as_f64().map(f64::to_bits),
        Some(want_fos.factor.to_bits())
    );

    // Every trial's series is stored under its own index, exactly as the solver reported it.
    assert!(collect.energy.len() > 2, "equilibrium and several trials");
    for (trial, want) in &collect.energy {
        let r = client
            .get(
                "/v1/jobs/{id}/energy",
                &[&id],
                &format!("trial={trial}&limit=100000"),
            )
            .await;
        assert_eq!(
            records(r.json["records"].as_array().unwrap()),
            *want,
            "trial {trial}"
        );
        let s = client
            .get(
                "/v1/jobs/{id}/slides",
                &[&id],
                &format!("trial={trial}&step=0"),
            )
            .await;
        assert_eq!(s.status, 200, "{}", s.text);
    }
    server.shutdown();
}

async fn slope_scenes_run_through_the_service_with_kinematics_and_fos(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);

    // The wedge example (strength reduction): the stored result carries fos and kinematics,
    // with the factor on the stable side of one, as in-process.
    let wedge = include_str!("../../../examples/wedge-slope.json");
    let submitted = c.post("/v1/jobs", &[], Some(wedge)).await;
    assert_eq!(submitted.status, 202, "{}", submitted.text);
    let id = submitted.json["id"].as_str().unwrap().to_string();
    let job = c.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");
    let result = c.get("/v1/jobs/{id}/result", &[&id], "").await;
    assert_eq!(result.status, 200, "{}", result.text);
    let doc: ResultDoc = serde_json::from_str(&result.text).expect("a result document");
    let expected = in_process(wedge);
    let (f, e) = (
        doc.fos.as_ref().expect("fos"),
        expected.fos.as_ref().unwrap(),
    );
    assert_eq!(f.factor.to_bits(), e.factor.to_bits());
    assert!(f.factor > 1.0);
    assert_eq!(doc.kinematics, expected.kinematics);
    let le = doc
        .kinematics
        .as_ref()
        .expect("kinematics")
        .summary
        .as_ref()
        .unwrap()
        .min_factor
        .as_ref()
        .unwrap()
        .factor;
    assert!((f.factor - le).abs() < 0.01 * le, "{} vs {le}", f.factor);

    // A 10,000-block slope: generated, set up and stepped by a worker; every block listed.
    let mut big = slopedem_bench::slope::slope_document(1.45);
    big["control"] = serde_json::json!({ "duration": 1.0, "max_steps": 50, "record_every": 10 });
    let submitted = c.post("/v1/jobs", &[], Some(&big.to_string())).await;
    assert_eq!(submitted.status, 202, "{}", submitted.text);
    let id = submitted.json["id"].as_str().unwrap().to_string();
    let job = c.wait_finished(&id, Duration::from_secs(300)).await;
    assert_eq!(job["status"], "done", "{job}");
    let result = c.get("/v1/jobs/{id}/result", &[&id], "").await;
    let doc: ResultDoc = serde_json::from_str(&result.text).expect("a result document");
    let generated = doc.diagnostics.generated.as_ref().expect("generated");
    let n = generated.blocks;
    assert!(n >= 10_000, "{n} blocks");
    assert_eq!(doc.steps, 50);
    let blocks = c.get("/v1/jobs/{id}/blocks", &[&id], "").await;
    assert_eq!(blocks.json["blocks"].as_array().unwrap().len(), n);
    println!(
        "10k slope via the service: {n} blocks, {} contacts, {} LPs, set-up {:.2} s, run {:.2} s",
        doc.diagnostics.contacts,
        doc.diagnostics.lumped_points,
        doc.diagnostics.setup_seconds,
        doc.wall_seconds
    );
    server.shutdown();
}

crate::both_stores!(
    a_factor_of_safety_job_stores_every_trial_and_the_report,
    sliding_block_lifecycle_matches_the_in_process_run_bit_for_bit,
    slope_scenes_run_through_the_service_with_kinematics_and_fos,
);
