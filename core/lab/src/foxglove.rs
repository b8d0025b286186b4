//! Foxglove message types (JSON encoding) and their `jsonschema` schemas.
//!
//! The structs follow the published `foxglove.*` JSON schemas field by field; the schemas
//! here keep the fields this crate writes (Foxglove recognises messages by schema name) and
//! stay within what Foxglove's JSON-schema reader accepts: every property has a `type` (or is
//! a `oneOf` of numeric `const`s) and every object lists its `properties`.

use serde::Serialize;
use serde_json::{Value, json};

/// Schema name of [`PosesInFrame`].
pub const POSES_IN_FRAME: &str = "foxglove.PosesInFrame";
/// Schema name of [`SceneUpdate`].
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// `time`: seconds and nanoseconds since the epoch (here: since the start of the run).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds.
    pub fn from_ns(ns: u64) -> Self {
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        Self {
            sec,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Nanoseconds of a simulation time in seconds, rounded; negative or NaN times give 0.
pub fn ns_from_s(t_s: f64) -> u64 {
    let ns = (t_s * 1e9).round();
    if ns >= 0.0 { ns as u64 } else { 0 }
}

/// `foxglove.Vector3` (also used for `foxglove.Point3`, same fields).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// `foxglove.Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// The identity rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// `foxglove.Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// Origin, identity orientation.
    pub const IDENTITY: Self = Self {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion::IDENTITY,
    };
}

/// `foxglove.Color`, components in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// `foxglove.PosesInFrame`.
#[derive(Clone, Debug, Serialize)]
pub struct PosesInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub poses: &'a [Pose],
}

/// `foxglove.LinePrimitive`; `type` 0 strip, 1 loop, 2 list.
#[derive(Clone, Debug, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `LinePrimitive.type` of independent segments 0-1, 2-3, …
pub const LINE_LIST: u8 = 2;

/// `foxglove.TriangleListPrimitive`: `points` taken three by three.
#[derive(Clone, Debug, Serialize)]
pub struct TriangleListPrimitive {
    pub pose: Pose,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.SceneEntity` with the primitive kinds this crate draws (others written empty).
#[derive(Clone, Debug, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: visible until replaced.
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: [(); 0],
    pub cubes: [(); 0],
    pub spheres: [(); 0],
    pub cylinders: [(); 0],
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TriangleListPrimitive>,
    pub texts: [(); 0],
    pub models: [(); 0],
}

/// `foxglove.KeyValuePair`.
#[derive(Clone, Debug, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.SceneUpdate` without deletions.
#[derive(Clone, Debug, Serialize)]
pub struct SceneUpdate {
    pub deletions: [(); 0],
    pub entities: Vec<SceneEntity>,
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn object(title: &str, fields: &[(&str, Value)]) -> Value {
    let properties: serde_json::Map<String, Value> = fields
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    let required: Vec<&str> = fields.iter().map(|(k, _)| *k).collect();
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

/// An enumeration as Foxglove expects it: `oneOf` numeric `const`s 0, 1, … titled by name.
fn one_of(title: &str, names: &[&str]) -> Value {
    let options: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(i, n)| json!({ "title": n, "const": i }))
        .collect();
    json!({ "title": title, "oneOf": options })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn time(title: &str) -> Value {
    json!({
        "type": "object",
        "title": title,
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        }
    })
}

fn xyz(title: &str) -> Value {
    object(title, &[("x", number()), ("y", number()), ("z", number())])
}

fn pose() -> Value {
    let quaternion = object(
        "foxglove.Quaternion",
        &[
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    );
    object(
        "foxglove.Pose",
        &[
            ("position", xyz("foxglove.Vector3")),
            ("orientation", quaternion),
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

fn indices() -> Value {
    array(json!({ "type": "integer", "minimum": 0 }))
}

/// JSON schema of [`PosesInFrame`].
pub fn poses_in_frame_schema() -> Value {
    object(
        POSES_IN_FRAME,
        &[
            ("timestamp", time("time")),
            ("frame_id", json!({ "type": "string" })),
            ("poses", array(pose())),
        ],
    )
}

/// JSON schema of [`SceneUpdate`].
pub fn scene_update_schema() -> Value {
    let line = object(
        "foxglove.LinePrimitive",
        &[
            (
                "type",
                one_of(
                    "foxglove.LineType",
                    &["LINE_STRIP", "LINE_LOOP", "LINE_LIST"],
                ),
            ),
            ("pose", pose()),
            ("thickness", number()),
            ("scale_invariant", json!({ "type": "boolean" })),
            ("points", array(xyz("foxglove.Point3"))),
            ("color", color()),
            ("colors", array(color())),
            ("indices", indices()),
        ],
    );
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        &[
            ("pose", pose()),
            ("points", array(xyz("foxglove.Point3"))),
            ("color", color()),
            ("colors", array(color())),
            ("indices", indices()),
        ],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        &[
            ("key", json!({ "type": "string" })),
            ("value", json!({ "type": "string" })),
        ],
    );
    let other = || array(json!({ "type": "object", "properties": {} }));
    let entity = object(
        "foxglove.SceneEntity",
        &[
            ("timestamp", time("time")),
            ("frame_id", json!({ "type": "string" })),
            ("id", json!({ "type": "string" })),
            ("lifetime", time("duration")),
            ("frame_locked", json!({ "type": "boolean" })),
            ("metadata", array(key_value)),
            ("arrows", other()),
            ("cubes", other()),
            ("spheres", other()),
            ("cylinders", other()),
            ("lines", array(line)),
            ("triangles", array(triangles)),
            ("texts", other()),
            ("models", other()),
        ],
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        &[
            ("timestamp", time("time")),
            (
                "type",
                one_of("foxglove.SceneEntityDeletionType", &["MATCHING_ID", "ALL"]),
            ),
            ("id", json!({ "type": "string" })),
        ],
    );
    object(
        SCENE_UPDATE,
        &[("deletions", array(deletion)), ("entities", array(entity))],
    )
}

/// JSON schema of a flat `{ "t_s": number, <name>: number, ... }` object (NaN is written `null`).
pub fn metrics_schema(title: &str, names: &[String]) -> Value {
    let mut fields = vec![("t_s", number())];
    fields.extend(names.iter().map(|n| (n.as_str(), number())));
    object(title, &fields)
}
