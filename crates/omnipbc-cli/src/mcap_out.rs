//! `run.mcap` (`omnipbc run --mcap`): the run as an MCAP file for Foxglove, with Foxglove's
//! schemas in their JSON-schema encoding and JSON messages (docs/report.md).
//!
//! JSON rather than protobuf: Foxglove reads `jsonschema` + `json` channels natively, the
//! messages need no code generator or descriptor set, and any MCAP reader can print them. The
//! schemas written here describe the fields we fill of Foxglove's published message types;
//! Foxglove recognises a message type by the schema's name (`foxglove.FrameTransform`, ...).
//!
//! Channels (log time = the run's time t, in ns from 0):
//!
//! | topic | schema | messages |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransform` | one per row: `world` -> `base_link`, the true pose |
//! | `/robot` | `foxglove.SceneUpdate` | the robot in `base_link` (body, three wheels coloured by their contact radius, the D_in and D_out circles): at t = 0 and whenever a contact radius changes |
//! | `/desired_path` | `foxglove.PosesInFrame` | one, at t = 0: the desired path in `world` |
//! | `/errors` | `omnipbc.Errors` | one per row: e_x, e_y (m), e_theta (rad), \|e_xy\| (m) |
//! | `/voltages` | `omnipbc.Voltages` | one per row: u1..u3 applied, V |
//! | `/energies` | `omnipbc.Energies` | one per row: V of eq. (12), its rate, the passivity balance of eq. (9), V m |
//! | `/contact_radii` | `omnipbc.ContactRadii` | one per row (wheels plant): L1..L3, m |
//! | `/contact_switches` | `foxglove.Log` | one per contact switch of a wheel |

use omnipbc_core::params::ContactRadius;
use omnipbc_sim::metrics::tracking_error;
use omnipbc_sim::report::Run;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The most poses of the desired path message.
pub const MAX_PATH_POSES: usize = 2000;

fn number() -> Value {
    json!({"type": "number"})
}
fn object(title: &str, props: &[(&str, Value)]) -> Value {
    let p: serde_json::Map<String, Value> = props
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    json!({"title": title, "type": "object", "properties": p})
}
fn array(item: Value) -> Value {
    json!({"type": "array", "items": item})
}
fn time() -> Value {
    json!({"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}
fn xyz(title: &str) -> Value {
    object(title, &[("x", number()), ("y", number()), ("z", number())])
}
fn quaternion() -> Value {
    object(
        "foxglove.Quaternion",
        &[
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}
fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        &[
            ("position", xyz("foxglove.Vector3")),
            ("orientation", quaternion()),
        ],
    )
}
fn color() -> Value {
    object(
        "foxglove.Color",
        &[
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

/// The schemas: (name, JSON schema).
pub fn schemas() -> Vec<(&'static str, Value)> {
    let string = json!({"type": "string"});
    let frame_transform = object(
        "foxglove.FrameTransform",
        &[
            ("timestamp", time()),
            ("parent_frame_id", string.clone()),
            ("child_frame_id", string.clone()),
            ("translation", xyz("foxglove.Vector3")),
            ("rotation", quaternion()),
        ],
    );
    let sized = |title: &str| {
        object(
            title,
            &[
                ("pose", pose_schema()),
                ("size", xyz("foxglove.Vector3")),
                ("color", color()),
            ],
        )
    };
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        &[
            ("pose", pose_schema()),
            ("size", xyz("foxglove.Vector3")),
            ("bottom_scale", number()),
            ("top_scale", number()),
            ("color", color()),
        ],
    );
    let line = object(
        "foxglove.LinePrimitive",
        &[
            (
                "type",
                json!({"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}),
            ),
            ("pose", pose_schema()),
            ("thickness", number()),
            ("scale_invariant", json!({"type": "boolean"})),
            ("points", array(xyz("foxglove.Point3"))),
            ("color", color()),
        ],
    );
    let entity = object(
        "foxglove.SceneEntity",
        &[
            ("timestamp", time()),
            ("frame_id", string.clone()),
            ("id", string.clone()),
            ("frame_locked", json!({"type": "boolean"})),
            ("cubes", array(sized("foxglove.CubePrimitive"))),
            ("cylinders", array(cylinder)),
            ("lines", array(line)),
        ],
    );
    let scene_update = object(
        "foxglove.SceneUpdate",
        &[
            ("deletions", array(json!({"type": "object"}))),
            ("entities", array(entity)),
        ],
    );
    let poses_in_frame = object(
        "foxglove.PosesInFrame",
        &[
            ("timestamp", time()),
            ("frame_id", string.clone()),
            ("poses", array(pose_schema())),
        ],
    );
    let log = object(
        "foxglove.Log",
        &[
            ("timestamp", time()),
            (
                "level",
                json!({"type": "integer", "description": "1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"}),
            ),
            ("message", string.clone()),
            ("name", string.clone()),
            ("file", string.clone()),
            ("line", json!({"type": "integer", "minimum": 0})),
        ],
    );
    let plain = |title: &str, keys: &[&str]| {
        let mut props: Vec<(&str, Value)> = vec![("t", number())];
        props.extend(keys.iter().map(|k| (*k, number())));
        object(title, &props)
    };
    vec![
        ("foxglove.FrameTransform", frame_transform),
        ("foxglove.SceneUpdate", scene_update),
        ("foxglove.PosesInFrame", poses_in_frame),
        ("foxglove.Log", log),
        (
            "omnipbc.Errors",
            plain("omnipbc.Errors", &["e_x", "e_y", "e_theta", "e_xy"]),
        ),
        (
            "omnipbc.Voltages",
            plain("omnipbc.Voltages", &["u1", "u2", "u3"]),
        ),
        (
            "omnipbc.Energies",
            plain(
                "omnipbc.Energies",
                &[
                    "lyapunov",
                    "lyapunov_rate",
                    "storage_change",
                    "supplied",
                    "dissipated",
                    "margin",
                ],
            ),
        ),
        (
            "omnipbc.ContactRadii",
            plain("omnipbc.ContactRadii", &["L1", "L2", "L3"]),
        ),
    ]
}

/// The topics and their schema names, in the order the channels are added.
pub const CHANNELS: [(&str, &str); 8] = [
    ("/tf", "foxglove.FrameTransform"),
    ("/robot", "foxglove.SceneUpdate"),
    ("/desired_path", "foxglove.PosesInFrame"),
    ("/contact_switches", "foxglove.Log"),
    ("/errors", "omnipbc.Errors"),
    ("/voltages", "omnipbc.Voltages"),
    ("/energies", "omnipbc.Energies"),
    ("/contact_radii", "omnipbc.ContactRadii"),
];

/// t (s, >= 0) in ns.
fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}
fn stamp(t: f64) -> Value {
    let ns = nanos(t);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}
fn yaw(theta: f64) -> Value {
    json!({"x": 0.0, "y": 0.0, "z": (0.5 * theta).sin(), "w": (0.5 * theta).cos()})
}
fn finite(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

const INNER: [f64; 4] = [0.09, 0.745, 0.812, 1.0];
const OUTER: [f64; 4] = [1.0, 0.498, 0.055, 1.0];
const SINGLE: [f64; 4] = [0.33, 0.33, 0.33, 1.0];

fn rgba(c: [f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

/// The robot entity in `base_link` with wheel `i` at contact radius `l[i]`.
fn robot_entity(run: &Run, t: f64, l: [f64; 3]) -> Value {
    let robot = run.scenario.true_robot.unwrap_or(run.scenario.robot);
    let r = robot.wheel_radius();
    let (inner, outer) = match robot.contact() {
        ContactRadius::Single(l) => (l, l),
        ContactRadius::Dual { inner, outer } => (inner, outer),
    };
    let body = outer + 0.015;
    let wheel = |i: usize| {
        let a = crate::report_html::WHEEL_ANGLES[i];
        let li = l[i];
        let c = if outer > inner {
            if (li - inner).abs() <= (li - outer).abs() {
                INNER
            } else {
                OUTER
            }
        } else {
            SINGLE
        };
        json!({
            "pose": {"position": {"x": li * a.cos(), "y": li * a.sin(), "z": r}, "orientation": yaw(a)},
            "size": {"x": 0.035, "y": 2.0 * r, "z": 2.0 * r},
            "color": rgba(c),
        })
    };
    let circle = |radius: f64| {
        let pts: Vec<Value> = (0..48)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 48.0;
                json!({"x": radius * a.cos(), "y": radius * a.sin(), "z": 0.005})
            })
            .collect();
        json!({"type": 1, "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": yaw(0.0)},
            "thickness": 0.004, "scale_invariant": false, "points": pts,
            "color": rgba([0.5, 0.5, 0.5, 1.0])})
    };
    json!({
        "timestamp": stamp(t),
        "frame_id": "base_link",
        "id": "robot",
        "frame_locked": true,
        "cylinders": [{
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.06}, "orientation": yaw(0.0)},
            "size": {"x": 2.0 * body, "y": 2.0 * body, "z": 0.1},
            "bottom_scale": 1.0, "top_scale": 1.0,
            "color": rgba([0.12, 0.47, 0.71, 0.35]),
        }],
        "cubes": [wheel(0), wheel(1), wheel(2), {
            "pose": {"position": {"x": body - 0.03, "y": 0.0, "z": 0.12}, "orientation": yaw(0.0)},
            "size": {"x": 0.06, "y": 0.02, "z": 0.02},
            "color": rgba([0.1, 0.1, 0.1, 1.0]),
        }],
        "lines": [circle(inner), circle(outer)],
    })
}

/// One message before writing: log time (ns), channel index into [`CHANNELS`], JSON.
type Pending = (u64, usize, Value);

fn messages(run: &Run) -> Vec<Pending> {
    let rec = &run.records;
    let mut out: Vec<Pending> = Vec::with_capacity(6 * rec.len());
    let h0 = run.passivity.first().map(|p| p.storage).unwrap_or(0.0);
    let l0 = match run
        .scenario
        .true_robot
        .unwrap_or(run.scenario.robot)
        .contact()
    {
        ContactRadius::Single(l) => l,
        ContactRadius::Dual { inner, outer } => 0.5 * (inner + outer),
    };
    let radii = |k: usize| -> [f64; 3] {
        run.contact
            .as_ref()
            .and_then(|c| c.radii.get(k).copied())
            .unwrap_or([l0; 3])
    };
    for (k, r) in rec.iter().enumerate() {
        let ns = nanos(r.t);
        out.push((
            ns,
            0,
            json!({
                "timestamp": stamp(r.t),
                "parent_frame_id": "world",
                "child_frame_id": "base_link",
                "translation": {"x": r.q.x, "y": r.q.y, "z": 0.0},
                "rotation": yaw(r.q.z),
            }),
        ));
        if k == 0 || radii(k) != radii(k - 1) {
            out.push((
                ns,
                1,
                json!({"deletions": [], "entities": [robot_entity(run, r.t, radii(k))]}),
            ));
        }
        let e = tracking_error(r);
        out.push((
            ns,
            4,
            json!({"t": r.t, "e_x": e.x, "e_y": e.y, "e_theta": e.z, "e_xy": e.x.hypot(e.y)}),
        ));
        out.push((
            ns,
            5,
            json!({"t": r.t, "u1": r.u.x, "u2": r.u.y, "u3": r.u.z}),
        ));
        let (l, p) = (run.lyapunov.get(k), run.passivity.get(k));
        out.push((
            ns,
            6,
            json!({
                "t": r.t,
                "lyapunov": finite(l.map_or(f64::NAN, |l| l.v)),
                "lyapunov_rate": finite(l.map_or(f64::NAN, |l| l.rate_direct)),
                "storage_change": finite(p.map_or(f64::NAN, |p| p.storage - h0)),
                "supplied": finite(p.map_or(f64::NAN, |p| p.supplied)),
                "dissipated": finite(p.map_or(f64::NAN, |p| p.dissipated)),
                "margin": finite(p.map_or(f64::NAN, |p| p.supplied - (p.storage - h0))),
            }),
        ));
        if run.contact.is_some() {
            let l = radii(k);
            out.push((ns, 7, json!({"t": r.t, "L1": l[0], "L2": l[1], "L3": l[2]})));
        }
    }
    if let Some(first) = rec.first() {
        let stride = rec.len().div_ceil(MAX_PATH_POSES).max(1);
        let poses: Vec<Value> = rec
            .iter()
            .step_by(stride)
            .chain(rec.last())
            .map(|r| {
                json!({"position": {"x": r.reference.q.x, "y": r.reference.q.y, "z": 0.0},
                    "orientation": yaw(r.reference.q.z)})
            })
            .collect();
        out.push((
            nanos(first.t),
            2,
            json!({"timestamp": stamp(first.t), "frame_id": "world", "poses": poses}),
        ));
    }
    if let Some(c) = &run.contact {
        for (i, times) in c.switch_times.iter().enumerate() {
            for &ts in times {
                // The radius after the switch: at the first row after it.
                let after = rec.iter().position(|r| r.t > ts).map(|k| c.radii[k][i]);
                let message = match after {
                    Some(l) => format!(
                        "wheel {} switched contact radius at t = {ts:.6} s: now L{} = {:.1} mm",
                        i + 1,
                        i + 1,
                        1e3 * l
                    ),
                    None => format!(
                        "wheel {} switched contact radius at t = {ts:.6} s (after the last row)",
                        i + 1
                    ),
                };
                out.push((
                    nanos(ts),
                    3,
                    json!({"timestamp": stamp(ts), "level": 2, "message": message,
                        "name": format!("wheel{}", i + 1), "file": "", "line": 0}),
                ));
            }
        }
    }
    // One log-time order for the whole file (stable: a row's messages keep their order).
    out.sort_by_key(|m| m.0);
    out
}

/// Writes `path` (run.mcap) for `run`.
pub fn write(path: &Path, run: &Run) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = File::create(path).map_err(|e| fail(&e))?;
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(concat!("omnipbc ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(|e| fail(&e))?;
    let mut schema_ids = BTreeMap::new();
    for (name, schema) in schemas() {
        let id = w
            .add_schema(name, "jsonschema", schema.to_string().as_bytes())
            .map_err(|e| fail(&e))?;
        schema_ids.insert(name, id);
    }
    let mut channel_ids = Vec::new();
    for (topic, schema) in CHANNELS {
        let id = w
            .add_channel(schema_ids[schema], topic, "json", &BTreeMap::new())
            .map_err(|e| fail(&e))?;
        channel_ids.push(id);
    }
    let mut sequence = [0u32; CHANNELS.len()];
    for (ns, ch, msg) in messages(run) {
        sequence[ch] += 1;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel_ids[ch],
                sequence: sequence[ch],
                log_time: ns,
                publish_time: ns,
            },
            msg.to_string().as_bytes(),
        )
        .map_err(|e| fail(&e))?;
    }
    w.finish().map_err(|e| fail(&e))?;
    Ok(())
}
