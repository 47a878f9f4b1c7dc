//! openapi.yaml describes exactly the routes the router serves, its references resolve, and
//! every route answers (with a documented response) on a live server.

use super::harness::{config, spec, Client, Server, TestDb};
use serde_json::Value;
use slopedem::http::route_table;
use std::collections::BTreeSet;

const METHODS: [&str; 5] = ["get", "post", "put", "delete", "patch"];

fn documented() -> BTreeSet<(String, String)> {
    let mut set = BTreeSet::new();
    for (path, item) in spec().doc["paths"].as_object().expect("paths") {
        for m in METHODS {
            if item.get(m).is_some() {
                set.insert((m.to_ascii_uppercase(), path.clone()));
            }
        }
    }
    set
}

#[test]
fn every_served_route_is_documented_and_every_documented_route_is_served() {
    let served: BTreeSet<(String, String)> = route_table()
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    let documented = documented();
    let undocumented: Vec<_> = served.difference(&documented).collect();
    let stale: Vec<_> = documented.difference(&served).collect();
    assert!(
        undocumented.is_empty(),
        "served but not in openapi.yaml: {undocumented:?}"
    );
    assert!(
        stale.is_empty(),
        "in openapi.yaml but not served: {stale:?}"
    );
    assert_eq!(spec().doc["openapi"], "3.1.0");
}

fn collect_refs(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(o) => {
            if let Some(Value::String(r)) = o.get("$ref") {
                out.push(r.clone());
            }
            o.values().for_each(|x| collect_refs(x, out));
        }
        Value::Array(a) => a.iter().for_each(|x| collect_refs(x, out)),
        _ => {}
    }
}

#[test]
fn every_reference_resolves_and_every_operation_documents_its_parameters_and_errors() {
    let doc = &spec().doc;
    let mut refs = Vec::new();
    collect_refs(doc, &mut refs);
    assert!(refs.len() > 50);
    for r in &refs {
        let pointer = r
            .strip_prefix('#')
            .unwrap_or_else(|| panic!("non-local $ref {r}"));
        assert!(doc.pointer(pointer).is_some(), "dangling $ref {r}");
    }
    for route in route_table() {
        let op = &doc["paths"][route.path][route.method.to_ascii_lowercase()];
        let params: Vec<String> = op["parameters"]
            .as_array()
            .map(|ps| {
                ps.iter()
                    .map(|p| spec().resolve(p)["name"].as_str().unwrap_or("").to_string())
                    .collect()
            })
            .unwrap_or_default();
        if route.path.contains("{id}") {
            assert!(
                params.contains(&"id".to_string()),
                "{} {} lacks the id parameter",
                route.method,
                route.path
            );
            assert!(
                op["responses"].get("404").is_some(),
                "{} {} lacks 404",
                route.method,
                route.path
            );
        }
        if route.authenticated {
            assert!(
                op["responses"].get("401").is_some(),
                "{} {} lacks 401",
                route.method,
                route.path
            );
            assert!(
                op.get("security").is_none(),
                "{} {} must use the global bearer security",
                route.method,
                route.path
            );
        } else {
            assert_eq!(
                op["security"],
                Value::Array(vec![]),
                "{} {} is open",
                route.method,
                route.path
            );
        }
    }
}

/// Every route answers on a live server with a response openapi.yaml documents (the
/// harness checks each body against its schema).
async fn every_route_answers_with_a_documented_response(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let client = Client::new(&server);
    let unknown = uuid::Uuid::now_v7().to_string();
    for route in route_table() {
        let args: Vec<&str> = if route.path.contains("{id}") {
            vec![unknown.as_str()]
        } else {
            vec![]
        };
        let body = (route.method == "POST").then(|| b"{}".to_vec());
        let r = client
            .call(route.method, route.path, &args, "", body, &[])
            .await;
        assert!(
            !matches!(r.code(), "route_not_found" | "method_not_allowed"),
            "{} {} is not served: {}",
            route.method,
            route.path,
            r.text
        );
        if route.path.contains("{id}") {
            assert_eq!(r.status, 404, "{} {}: {}", route.method, route.path, r.text);
        }
    }
    let yaml = client.get("/openapi.yaml", &[], "").await;
    assert_eq!(yaml.status, 200);
    assert_eq!(
        yaml.text,
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap()
    );
    server.shutdown();
}

crate::both_stores!(every_route_answers_with_a_documented_response,);
