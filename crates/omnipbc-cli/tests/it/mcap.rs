//! `run.mcap` read back with the `mcap` crate's reader (not the writer's code): the schemas
//! and channels Foxglove needs, message counts derived from timeseries.csv and metrics.json,
//! log times in order, and the `/tf` poses equal to the CSV's.

#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use crate::common::{read_csv, scenarios_dir, BIN};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

struct Csv {
    head: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let (head, rows) = read_csv(path);
        Csv { head, rows }
    }
    fn col(&self, name: &str) -> usize {
        self.head
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    }
}

/// Runs `scenarios/<stem>.toml` with `--mcap`; returns the output directory's parent.
fn run(stem: &str) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .arg("run")
        .arg(scenarios_dir().join(format!("{stem}.toml")))
        .arg("--out")
        .arg(tmp.path().join("out"))
        .args(["--no-plots", "--mcap"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    tmp
}

const EXPECTED: [(&str, &str); 8] = [
    ("/tf", "foxglove.FrameTransform"),
    ("/robot", "foxglove.SceneUpdate"),
    ("/desired_path", "foxglove.PosesInFrame"),
    ("/contact_switches", "foxglove.Log"),
    ("/errors", "omnipbc.Errors"),
    ("/voltages", "omnipbc.Voltages"),
    ("/energies", "omnipbc.Energies"),
    ("/contact_radii", "omnipbc.ContactRadii"),
];

struct Read {
    counts: BTreeMap<String, usize>,
    /// The first message of each topic.
    first: BTreeMap<String, serde_json::Value>,
    tf: Vec<(u64, serde_json::Value)>,
    logs: Vec<serde_json::Value>,
}

fn read_back(path: &Path) -> Read {
    let buf = std::fs::read(path).expect("run.mcap");
    let summary = mcap::Summary::read(&buf)
        .expect("a valid summary")
        .expect("a summary section");
    let topics: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    assert_eq!(topics.len(), EXPECTED.len(), "{topics:?}");
    for (topic, schema) in EXPECTED {
        let (name, enc, msg_enc) = &topics[topic];
        assert_eq!(name, schema, "{topic}");
        assert_eq!(enc, "jsonschema", "{topic}");
        assert_eq!(msg_enc, "json", "{topic}");
    }
    for s in summary.schemas.values() {
        let doc: serde_json::Value = serde_json::from_slice(&s.data).expect("the schema is JSON");
        assert_eq!(doc["title"], s.name.as_str());
        assert_eq!(doc["type"], "object");
    }
    let mut counts = BTreeMap::new();
    let mut first = BTreeMap::new();
    let mut tf = Vec::new();
    let mut logs = Vec::new();
    let mut last_time = 0u64;
    let mut last_seq: BTreeMap<String, u32> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).expect("messages") {
        let m = m.expect("a valid message");
        assert!(
            m.log_time >= last_time,
            "log times go back at {}",
            m.log_time
        );
        last_time = m.log_time;
        let topic = m.channel.topic.clone();
        let seq = last_seq.entry(topic.clone()).or_insert(0);
        assert_eq!(m.sequence, *seq + 1, "{topic}: sequence");
        *seq = m.sequence;
        let doc: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON message");
        first.entry(topic.clone()).or_insert_with(|| doc.clone());
        match topic.as_str() {
            "/tf" => tf.push((m.log_time, doc)),
            "/contact_switches" => logs.push(doc),
            _ => {}
        }
        *counts.entry(topic).or_insert(0) += 1;
    }
    let total: usize = counts.values().sum();
    assert_eq!(
        summary.stats.expect("statistics").message_count,
        total as u64
    );
    Read {
        counts,
        first,
        tf,
        logs,
    }
}

#[test]
fn paper_run_mcap_has_foxglove_schemas_and_the_csv_counts() {
    let tmp = run("paper-circle");
    let out = tmp.path().join("out");
    let csv = Csv::read(&out.join("timeseries.csv"));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let r = read_back(&out.join("run.mcap"));
    let n = csv.rows.len();
    for topic in ["/tf", "/errors", "/voltages", "/energies", "/contact_radii"] {
        assert_eq!(r.counts.get(topic), Some(&n), "{topic}");
    }
    assert_eq!(r.counts.get("/desired_path"), Some(&1));
    // The scene is re-sent at t = 0 and at every row where a contact radius changed.
    let l: Vec<usize> = ["L1", "L2", "L3"].iter().map(|c| csv.col(c)).collect();
    let changes = (1..n)
        .filter(|&k| l.iter().any(|&c| csv.rows[k][c] != csv.rows[k - 1][c]))
        .count();
    assert!(changes > 10, "{changes}");
    assert_eq!(r.counts.get("/robot"), Some(&(1 + changes)));
    // One log message per contact switch that metrics.json counts.
    let switches: u64 = metrics["contact"]["switch_count"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(r.logs.len() as u64, switches);
    assert!(r.logs.iter().all(|d| d["message"]
        .as_str()
        .unwrap()
        .contains("switched contact radius")));
    // /tf carries the CSV's true pose at the CSV's time.
    let (t, x, y, th) = (csv.col("t"), csv.col("x"), csv.col("y"), csv.col("theta"));
    for k in [0, n / 3, n - 1] {
        let (ns, doc) = &r.tf[k];
        let row = &csv.rows[k];
        assert!((*ns as f64 * 1e-9 - row[t]).abs() < 1e-9);
        assert_eq!(doc["parent_frame_id"], "world");
        assert_eq!(doc["child_frame_id"], "base_link");
        assert!((doc["translation"]["x"].as_f64().unwrap() - row[x]).abs() < 1e-12);
        assert!((doc["translation"]["y"].as_f64().unwrap() - row[y]).abs() < 1e-12);
        let q = &doc["rotation"];
        let yaw = 2.0 * q["z"].as_f64().unwrap().atan2(q["w"].as_f64().unwrap());
        let d = (yaw - row[th]).rem_euclid(std::f64::consts::TAU);
        assert!(
            d.min(std::f64::consts::TAU - d) < 1e-9,
            "{yaw} vs {}",
            row[th]
        );
    }
}

#[test]
fn the_shipped_foxglove_layout_plots_fields_the_file_has() {
    let tmp = run("paper-circle");
    let r = read_back(&tmp.path().join("out/run.mcap"));
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove/omnipbc-layout.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let mut paths = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').unwrap();
            let msg = r
                .first
                .get(topic)
                .unwrap_or_else(|| panic!("{id}: {value}: no topic {topic}"));
            assert!(msg[field].is_number(), "{id}: {value}: no number {field}");
            paths += 1;
        }
        if let Some(topic) = panel["topicToRender"].as_str() {
            assert!(r.counts.contains_key(topic), "{id}: {topic}");
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|t| t.0)
        {
            assert!(r.counts.contains_key(topic.as_str()), "{id}: {topic}");
        }
    }
    assert!(paths >= 10, "{paths}");
}

#[test]
fn nominal_run_mcap_has_no_contact_messages() {
    // The nominal plant has no per-wheel contact: the channels exist, no switches, no radii,
    // and the scene is sent once.
    let tmp = run("paper-circle-nominal");
    let out = tmp.path().join("out");
    let n = Csv::read(&out.join("timeseries.csv")).rows.len();
    let r = read_back(&out.join("run.mcap"));
    assert_eq!(r.counts.get("/tf"), Some(&n));
    assert_eq!(r.counts.get("/robot"), Some(&1));
    assert_eq!(r.counts.get("/contact_switches"), None);
    assert_eq!(r.counts.get("/contact_radii"), None);
}

#[test]
fn run_without_the_flag_writes_no_mcap() {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .arg("run")
        .arg(scenarios_dir().join("paper-circle-nominal.toml"))
        .arg("--out")
        .arg(tmp.path().join("out"))
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(!tmp.path().join("out/run.mcap").exists());
    assert!(tmp.path().join("out/report.html").is_file());
}
