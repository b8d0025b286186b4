//! `trajectory.mcap`: poses, scene and metrics for Foxglove Studio (JSON messages).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use coflyers_sim::record::{MetricSeries, Scene, Trajectory};
use mcap::records::MessageHeader;
use serde::Serialize;
use serde::ser::SerializeMap;

use crate::bounds::{self, Aabb};
use crate::foxglove::{self as fg, Time, ns_from_s};
use crate::orientation::quat_from_yaw_roll_pitch;
use crate::{LabError, atomic, validate};

/// File name inside a run directory.
pub const FILE_NAME: &str = "trajectory.mcap";
/// Topic of one `foxglove.PosesInFrame` per recorded frame.
pub const POSES_TOPIC: &str = "/swarm/poses";
/// Topic of the one `foxglove.SceneUpdate` drawing the arena and map faces.
pub const SCENE_TOPIC: &str = "/swarm/scene";
/// Topic of one flat metrics object per upper step.
pub const METRICS_TOPIC: &str = "/metrics";
/// Schema name of the `/metrics` messages.
pub const METRICS_SCHEMA: &str = "coflyers.Metrics";
/// Reference frame of every message.
pub const FRAME_ID: &str = "world";

/// Writes the recording to `path` (atomically).
///
/// Messages are in log-time order: the scene at the earliest recorded time, then poses and
/// metrics merged by time. Log and publish times are the simulation time in ns.
pub fn write(
    path: &Path,
    trajectory: &Trajectory,
    metrics: &MetricSeries,
    scene: &Scene,
) -> Result<(), LabError> {
    validate::trajectory(trajectory)?;
    validate::metrics(metrics)?;
    atomic::write_atomic(path, |out| {
        write_to(out, trajectory, metrics, scene).map_err(|e| match e {
            WriteError::Mcap(source) => LabError::Mcap {
                path: path.to_owned(),
                error: source,
            },
            WriteError::Json(source) => LabError::Json {
                path: path.to_owned(),
                error: source,
            },
        })
    })
}

enum WriteError {
    Mcap(mcap::McapError),
    Json(serde_json::Error),
}

impl From<mcap::McapError> for WriteError {
    fn from(e: mcap::McapError) -> Self {
        Self::Mcap(e)
    }
}

impl From<serde_json::Error> for WriteError {
    fn from(e: serde_json::Error) -> Self {
        Self::Json(e)
    }
}

/// One channel plus its running sequence number.
struct Channel {
    id: u16,
    sequence: u32,
}

struct Recorder<'w> {
    mcap: mcap::Writer<&'w mut BufWriter<File>>,
    buf: Vec<u8>,
}

impl<'w> Recorder<'w> {
    fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &serde_json::Value,
    ) -> Result<Channel, WriteError> {
        let data = serde_json::to_vec(schema)?;
        let schema_id = self.mcap.add_schema(schema_name, "jsonschema", &data)?;
        let id = self
            .mcap
            .add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        Ok(Channel { id, sequence: 0 })
    }

    fn message<T: Serialize>(
        &mut self,
        ch: &mut Channel,
        log_time: u64,
        msg: &T,
    ) -> Result<(), WriteError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)?;
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: ch.sequence,
            log_time,
            publish_time: log_time,
        };
        ch.sequence = ch.sequence.wrapping_add(1);
        self.mcap.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }
}

fn write_to(
    out: &mut BufWriter<File>,
    trajectory: &Trajectory,
    metrics: &MetricSeries,
    scene: &Scene,
) -> Result<(), WriteError> {
    let mut rec = Recorder {
        mcap: mcap::Writer::new(out)?,
        buf: Vec::new(),
    };
    let mut scene_ch = rec.channel(SCENE_TOPIC, fg::SCENE_UPDATE, &fg::scene_update_schema())?;
    let mut poses_ch = rec.channel(
        POSES_TOPIC,
        fg::POSES_IN_FRAME,
        &fg::poses_in_frame_schema(),
    )?;
    let metrics_schema = fg::metrics_schema(METRICS_SCHEMA, &metrics.names);
    let mut metrics_ch = rec.channel(METRICS_TOPIC, METRICS_SCHEMA, &metrics_schema)?;

    let first = |t: &[f64]| t.first().map_or(u64::MAX, |&t| ns_from_s(t));
    let start = first(&trajectory.times_s).min(first(&metrics.times_s));
    let start = if start == u64::MAX { 0 } else { start };
    let arena = bounds::arena_box(&scene.arena, trajectory);
    rec.message(
        &mut scene_ch,
        start,
        &scene_update(Time::from_ns(start), &arena, scene),
    )?;

    let mut poses = Vec::with_capacity(trajectory.n_agents);
    let (mut m, mut k) = (0, 0);
    while m < trajectory.len() || k < metrics.len() {
        let t_pose = trajectory
            .times_s
            .get(m)
            .map_or(u64::MAX, |&t| ns_from_s(t));
        let t_metric = metrics.times_s.get(k).map_or(u64::MAX, |&t| ns_from_s(t));
        if t_pose <= t_metric {
            poses.clear();
            poses.extend(trajectory.frame(m).iter().map(|a| {
                let [yaw, roll, pitch] = a.attitude_rad;
                let [x, y, z, w] = quat_from_yaw_roll_pitch(yaw, roll, pitch);
                fg::Pose {
                    position: a.position_m.into(),
                    orientation: fg::Quaternion { x, y, z, w },
                }
            }));
            let msg = fg::PosesInFrame {
                timestamp: Time::from_ns(t_pose),
                frame_id: FRAME_ID,
                poses: &poses,
            };
            rec.message(&mut poses_ch, t_pose, &msg)?;
            m += 1;
        } else {
            let row = MetricRow {
                t_s: metrics.times_s[k],
                names: &metrics.names,
                values: metrics.row(k),
            };
            rec.message(&mut metrics_ch, t_metric, &row)?;
            k += 1;
        }
    }
    rec.mcap.finish()?;
    Ok(())
}

/// `{ "t_s": t, <name>: value, ... }`.
struct MetricRow<'a> {
    t_s: f64,
    names: &'a [String],
    values: &'a [f64],
}

impl Serialize for MetricRow<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.names.len() + 1))?;
        map.serialize_entry("t_s", &self.t_s)?;
        for (name, value) in self.names.iter().zip(self.values) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// The arena as a wire box, plus the map faces as one triangle list if there are any.
fn scene_update(timestamp: Time, arena: &Aabb, scene: &Scene) -> fg::SceneUpdate {
    let entity = |id: &str, lines, triangles| fg::SceneEntity {
        timestamp,
        frame_id: FRAME_ID.to_owned(),
        id: id.to_owned(),
        lifetime: Time::default(),
        frame_locked: false,
        metadata: Vec::new(),
        arrows: [],
        cubes: [],
        spheres: [],
        cylinders: [],
        lines,
        triangles,
        texts: [],
        models: [],
    };
    let wire = fg::LinePrimitive {
        kind: fg::LINE_LIST,
        pose: fg::Pose::IDENTITY,
        thickness: 2.0,
        scale_invariant: true,
        points: box_edges(arena),
        color: fg::Color {
            r: 0.2,
            g: 0.2,
            b: 0.2,
            a: 1.0,
        },
        colors: Vec::new(),
        indices: Vec::new(),
    };
    let mut entities = vec![entity("arena", vec![wire], Vec::new())];
    if !scene.faces.is_empty() {
        let triangles = fg::TriangleListPrimitive {
            pose: fg::Pose::IDENTITY,
            points: scene
                .faces
                .iter()
                .flat_map(|f| [f.a_m.into(), f.b_m.into(), f.c_m.into()])
                .collect(),
            color: fg::Color {
                r: 0.75,
                g: 0.75,
                b: 0.75,
                a: 0.6,
            },
            colors: Vec::new(),
            indices: Vec::new(),
        };
        entities.push(entity("faces", Vec::new(), vec![triangles]));
    }
    fg::SceneUpdate {
        deletions: [],
        entities,
    }
}

/// The 12 edges of `b` as 24 line-list points.
fn box_edges(b: &Aabb) -> Vec<fg::Vector3> {
    let corner = |i: usize| -> [f64; 3] {
        std::array::from_fn(|k| if i >> k & 1 == 1 { b.max[k] } else { b.min[k] })
    };
    let mut points = Vec::with_capacity(24);
    for i in 0..8usize {
        for k in 0..3 {
            let j = i | 1 << k;
            if j != i {
                points.push(corner(i).into());
                points.push(corner(j).into());
            }
        }
    }
    points
}
