mod common;

use std::collections::BTreeMap;

use coflyers_lab::mcap_writer::{self, METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC};
use coflyers_lab::orientation::quat_from_yaw_roll_pitch;
use serde_json::Value;

/// The rules of Foxglove's JSON-schema reader (`parseJsonSchema` in its mcap-support package):
/// an object schema lists `properties`; each property is a `oneOf` of numeric `const`s or has a
/// `type` among boolean, string, number, integer, object, array; array items likewise (no
/// nested arrays).
fn foxglove_readable(schema: &Value, at: &str) {
    assert_eq!(schema["type"], "object", "{at}: not an object schema");
    let props = schema["properties"]
        .as_object()
        .unwrap_or_else(|| panic!("{at}: no properties"));
    for (name, field) in props {
        let at = format!("{at}.{name}");
        if let Some(options) = field.get("oneOf") {
            assert!(
                options
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|o| o["const"].is_number()),
                "{at}"
            );
            continue;
        }
        match field["type"].as_str() {
            Some("boolean" | "string" | "number" | "integer") => {}
            Some("object") => foxglove_readable(field, &at),
            Some("array") => match field["items"]["type"].as_str() {
                Some("boolean" | "string" | "number" | "integer") => {}
                Some("object") => foxglove_readable(&field["items"], &at),
                other => panic!("{at}: unsupported array item type {other:?}"),
            },
            other => panic!("{at}: unsupported type {other:?}"),
        }
    }
}

/// Minimal JSON-schema check: `type`, `oneOf` consts, `properties`, `required`, `items`.
fn conforms(schema: &Value, v: &Value, at: &str) {
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            other => panic!("unknown type {other}"),
        };
        assert!(ok, "{at}: {v} is not {t}");
    }
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        assert!(
            options.iter().any(|o| o["const"] == *v),
            "{at}: {v} not in {options:?}"
        );
    }
    if let Some(required) = schema.get("required").and_then(Value::as_array) {
        for r in required {
            assert!(v.get(r.as_str().unwrap()).is_some(), "{at}: missing {r}");
        }
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, s) in props {
            if let Some(field) = v.get(k) {
                conforms(s, field, &format!("{at}.{k}"));
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
        arr.iter()
            .enumerate()
            .for_each(|(i, e)| conforms(items, e, &format!("{at}[{i}]")));
    }
}

/// serde_json's default float parser may be one ulp off; the writer's output is exact.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-15 * b.abs().max(1.0)
}

fn assert_close<const N: usize>(got: [&Value; N], want: [f64; N]) {
    let got = got.map(|v| v.as_f64().unwrap());
    assert!(
        got.iter().zip(&want).all(|(&a, &b)| close(a, b)),
        "{got:?} != {want:?}"
    );
}

struct Read {
    /// (topic, log_time, publish_time, sequence, message).
    messages: Vec<(String, u64, u64, u32, Value)>,
    summary: mcap::Summary,
}

fn write_and_read(scene: &coflyers_sim::record::Scene) -> (coflyers_sim::record::Trajectory, Read) {
    let t = common::circles(3, 21);
    let m = common::metrics(41);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(mcap_writer::FILE_NAME);
    mcap_writer::write(&path, &t, &m, scene).unwrap();
    assert_eq!(common::dir_entries(dir.path()), [mcap_writer::FILE_NAME]);
    let bytes = std::fs::read(&path).unwrap();
    let mut schemas_seen = BTreeMap::new();
    let messages = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|msg| {
            let msg = msg.unwrap();
            let schema = msg
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(msg.channel.message_encoding, "json");
            let schema_json: Value = serde_json::from_slice(&schema.data).unwrap();
            foxglove_readable(&schema_json, &schema.name);
            let value: Value = serde_json::from_slice(&msg.data).unwrap();
            conforms(&schema_json, &value, &msg.channel.topic);
            schemas_seen.insert(msg.channel.topic.clone(), schema.name.clone());
            (
                msg.channel.topic.clone(),
                msg.log_time,
                msg.publish_time,
                msg.sequence,
                value,
            )
        })
        .collect();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    assert_eq!(schemas_seen[POSES_TOPIC], "foxglove.PosesInFrame");
    assert_eq!(schemas_seen[SCENE_TOPIC], "foxglove.SceneUpdate");
    assert_eq!(schemas_seen[METRICS_TOPIC], mcap_writer::METRICS_SCHEMA);
    (t, Read { messages, summary })
}

fn on<'a>(
    r: &'a Read,
    topic: &'a str,
) -> impl Iterator<Item = &'a (String, u64, u64, u32, Value)> + 'a {
    r.messages.iter().filter(move |m| m.0 == topic)
}

#[test]
fn channels_counts_and_time_order() {
    let (_, r) = write_and_read(&common::scene());
    let stats = r.summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 1 + 21 + 41);
    assert_eq!(stats.channel_count, 3);
    let mut topics: Vec<&str> = r
        .summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    topics.sort();
    assert_eq!(topics, [METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC]);
    assert_eq!(on(&r, SCENE_TOPIC).count(), 1);
    assert_eq!(on(&r, POSES_TOPIC).count(), 21);
    assert_eq!(on(&r, METRICS_TOPIC).count(), 41);
    assert_eq!(r.messages[0].0, SCENE_TOPIC);
    assert_eq!(r.messages[0].1, 0);
    assert!(
        r.messages.windows(2).all(|w| w[0].1 <= w[1].1),
        "log times not monotone"
    );
    assert!(
        r.messages.iter().all(|m| m.1 == m.2),
        "publish time differs from log time"
    );
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (0, 2_000_000_000)
    );
    for topic in [POSES_TOPIC, METRICS_TOPIC] {
        let seq: Vec<u32> = on(&r, topic).map(|m| m.3).collect();
        assert_eq!(seq, (0..seq.len() as u32).collect::<Vec<_>>());
    }
}

#[test]
fn poses_match_the_trajectory() {
    let (t, r) = write_and_read(&common::scene());
    for (m, (_, log_time, _, _, v)) in on(&r, POSES_TOPIC).enumerate() {
        assert_eq!(*log_time, (t.times_s[m] * 1e9).round() as u64);
        assert_eq!(v["frame_id"], "world");
        let ns = v["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
            + v["timestamp"]["nsec"].as_u64().unwrap();
        assert_eq!(ns, *log_time);
        let poses = v["poses"].as_array().unwrap();
        assert_eq!(poses.len(), 3);
        for (a, p) in t.frame(m).iter().zip(poses) {
            let pos = &p["position"];
            assert_close([&pos["x"], &pos["y"], &pos["z"]], a.position_m);
            let [yaw, roll, pitch] = a.attitude_rad;
            let q = quat_from_yaw_roll_pitch(yaw, roll, pitch);
            let o = &p["orientation"];
            assert_close([&o["x"], &o["y"], &o["z"], &o["w"]], q);
        }
    }
}

#[test]
fn metrics_messages_are_flat_objects() {
    let (_, r) = write_and_read(&common::scene());
    let m = common::metrics(41);
    for (k, (_, log_time, _, _, v)) in on(&r, METRICS_TOPIC).enumerate() {
        assert_eq!(*log_time, (m.times_s[k] * 1e9).round() as u64);
        let obj = v.as_object().unwrap();
        assert_eq!(obj.len(), 4);
        assert_close([&obj["t_s"]], [m.times_s[k]]);
        for (name, value) in m.names.iter().zip(m.row(k)) {
            assert_close([&obj[name]], [*value]);
        }
    }
}

#[test]
fn scene_draws_the_arena_box() {
    let (_, r) = write_and_read(&common::scene());
    let v = &on(&r, SCENE_TOPIC).next().unwrap().4;
    let entities = v["entities"].as_array().unwrap();
    assert_eq!(entities.len(), 1);
    let lines = entities[0]["lines"].as_array().unwrap();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["type"], 2);
    let pts: Vec<[f64; 3]> = lines[0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            [
                p["x"].as_f64().unwrap(),
                p["y"].as_f64().unwrap(),
                p["z"].as_f64().unwrap(),
            ]
        })
        .collect();
    assert_eq!(pts.len(), 24);
    let arena = common::arena();
    for p in &pts {
        for k in 0..3 {
            assert!(
                p[k] == arena.min_m[k] || p[k] == arena.max_m[k],
                "{p:?} is not a corner"
            );
        }
    }
    // Every segment is an edge: the two ends differ along exactly one axis.
    for seg in pts.chunks(2) {
        assert_eq!(
            (0..3).filter(|&k| seg[0][k] != seg[1][k]).count(),
            1,
            "{seg:?}"
        );
    }
    let mut corners = pts.clone();
    corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
    corners.dedup();
    assert_eq!(corners.len(), 8);
    assert!(entities[0]["triangles"].as_array().unwrap().is_empty());
}

#[test]
fn scene_draws_faces_as_triangles() {
    let scene = common::scene_with_face();
    let (_, r) = write_and_read(&scene);
    let v = &on(&r, SCENE_TOPIC).next().unwrap().4;
    let entities = v["entities"].as_array().unwrap();
    assert_eq!(entities.len(), 2);
    let tri = &entities[1]["triangles"][0];
    let pts = tri["points"].as_array().unwrap();
    assert_eq!(pts.len(), 3);
    assert_eq!(pts[2]["z"], 6.0);
    assert_eq!(pts[1]["x"], 5.0);
}
