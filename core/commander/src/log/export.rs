//! Export of a flight log for analysis: CSV (one row per drone per tick) and MCAP (JSON
//! messages with a JSON Schema per channel, for Foxglove and friends).
//!
//! MCAP channels: `/commander/tick` (timing, plugin generation, event bits),
//! `/drone/<id>/state` (what the plugin saw), `/drone/<id>/command` (what it returned and what
//! was sent) and `/commander/events` (log events, each placed at the first tick record of its
//! tick). Message log times are the tick's `stamp_ns`. Non-finite floats become JSON `null`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use serde_json::{Value, json};

use super::event::LogEvent;
use super::reader::{FlightLogReader, Frame};
use super::record::{DroneTick, TickRecord};
use super::{LogError, row_in_plugin};

/// What an export wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportSummary {
    /// Tick records exported.
    pub ticks: u64,
    /// Log events exported (MCAP only; CSV has no event rows).
    pub events: u64,
    /// CSV rows or MCAP messages written.
    pub rows: u64,
    /// The log ended in a torn frame (exported up to the last good one).
    pub torn_tail: bool,
}

/// CSV column names, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "tick",
    "time_s",
    "stamp_ns",
    "generation",
    "events",
    "plugin_ran",
    "drone",
    "in_plugin",
    "mode",
    "obs_flags",
    "pose_age_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "yaw_rad",
    "plugin_mode",
    "cmd_x_m",
    "cmd_y_m",
    "cmd_z_m",
    "cmd_yaw_rad",
    "cmd_vx_mps",
    "cmd_vy_mps",
    "cmd_vz_mps",
    "cmd_yaw_rate_radps",
    "cmd_ax_mps2",
    "cmd_ay_mps2",
    "cmd_az_mps2",
    "cmd_yaw_acc_radps2",
    "sent_kind",
    "sent_v0",
    "sent_v1",
    "sent_v2",
    "sent_v3",
    "sent_v4",
    "sent_v5",
    "sent_v6",
    "sent_v7",
    "sent_v8",
    "sent_v9",
    "sent_v10",
    "sent_v11",
    "sent_v12",
    "sent_v13",
    "sent_v14",
    "sent_v15",
    "safety_flags",
    "bridge_flags",
    "battery_frac",
    "lateness_us",
    "tick_us",
];

fn export_err(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Export {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes one CSV row per drone per tick of the log at `log` to `out`. The sent command's
/// payload fills `sent_v0..` up to its kind's length; the rest are empty.
pub fn export_csv(log: &Path, out: &Path) -> Result<ExportSummary, LogError> {
    let (_header, mut reader) = FlightLogReader::open(log)?;
    let mut w = csv::Writer::from_path(out).map_err(|e| export_err(out, e))?;
    w.write_record(CSV_COLUMNS)
        .map_err(|e| export_err(out, e))?;
    let mut summary = ExportSummary::default();
    let mut fields: Vec<String> = Vec::with_capacity(CSV_COLUMNS.len());
    while let Some(frame) = reader.next_frame()? {
        let Frame::Tick(rec) = frame else { continue };
        summary.ticks += 1;
        for row in rec.drones() {
            fields.clear();
            csv_fields(rec, row, &mut fields);
            w.write_record(&fields).map_err(|e| export_err(out, e))?;
            summary.rows += 1;
        }
    }
    w.flush().map_err(|e| export_err(out, e))?;
    summary.torn_tail = reader.torn_tail();
    Ok(summary)
}

fn csv_fields(rec: &TickRecord, row: &DroneTick, f: &mut Vec<String>) {
    let o = &row.observation;
    let c = &row.plugin_command;
    f.push(rec.tick.to_string());
    f.push(rec.time_s.to_string());
    f.push(rec.stamp_ns.to_string());
    f.push(rec.plugin_generation.to_string());
    f.push(rec.events.to_string());
    f.push(rec.plugin_ran.to_string());
    f.push(o.id.to_string());
    f.push(u32::from(row_in_plugin(row)).to_string());
    f.push(row.mode.to_string());
    f.push(o.flags.to_string());
    f.push(row.pose_age_s.to_string());
    for v in o.position_m.iter().chain(&o.velocity_mps) {
        f.push(v.to_string());
    }
    f.push(o.attitude_rad[0].to_string());
    f.push(c.mode.name().to_string());
    for v in c.rows() {
        f.push(v.to_string());
    }
    f.push(row.sent.kind.name().to_string());
    let n = row.sent.kind.payload_len().unwrap_or(16);
    for (i, v) in row.sent.values.iter().enumerate() {
        f.push(if i < n { v.to_string() } else { String::new() });
    }
    f.push(row.safety_flags.to_string());
    f.push(row.bridge_flags.to_string());
    f.push(row.battery_frac.to_string());
    f.push((rec.lateness_ns as f64 / 1e3).to_string());
    f.push((rec.duration_ns as f64 / 1e3).to_string());
}

const TICK_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"commander tick","type":"object","properties":{"tick":{"type":"integer"},"time_s":{"type":"number"},"dt_s":{"type":"number"},"stamp_ns":{"type":"integer"},"lateness_ns":{"type":"integer"},"duration_ns":{"type":"integer"},"plugin_generation":{"type":"integer"},"events":{"type":"integer"},"rng_draws":{"type":"integer"},"n_drones":{"type":"integer"},"plugin_ran":{"type":"integer"}}}"#;

const VEC3: &str =
    r#"{"type":"array","items":{"type":["number","null"]},"minItems":3,"maxItems":3}"#;

fn state_schema() -> String {
    format!(
        r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"drone state","type":"object","properties":{{"tick":{{"type":"integer"}},"drone":{{"type":"integer"}},"flags":{{"type":"integer"}},"bridge_flags":{{"type":"integer"}},"battery_frac":{{"type":["number","null"]}},"mode":{{"type":"integer"}},"in_plugin":{{"type":"boolean"}},"pose_age_s":{{"type":["number","null"]}},"position_m":{VEC3},"velocity_mps":{VEC3},"acceleration_mps2":{VEC3},"attitude_rad":{VEC3}}}}}"#
    )
}

fn command_schema() -> String {
    format!(
        r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"drone command","type":"object","properties":{{"tick":{{"type":"integer"}},"drone":{{"type":"integer"}},"plugin_mode":{{"type":"string"}},"plugin":{{"type":"object","properties":{{"position_m":{VEC3},"yaw_rad":{{"type":["number","null"]}},"velocity_mps":{VEC3},"yaw_rate_radps":{{"type":["number","null"]}},"acceleration_mps2":{VEC3},"yaw_acceleration_radps2":{{"type":["number","null"]}}}}}},"sent_kind":{{"type":"string"}},"sent_kind_id":{{"type":"integer"}},"sent_values":{{"type":"array","items":{{"type":["number","null"]}}}},"safety_flags":{{"type":"integer"}}}}}}"#
    )
}

const EVENT_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"commander log event","type":"object","properties":{"event":{"type":"string","enum":["plugin_swap","plugin_revert","params","control","fault","link","mission"]},"tick":{"type":"integer"}},"required":["event","tick"]}"#;

fn event_tick(e: &LogEvent) -> u64 {
    match e {
        LogEvent::PluginSwap { tick, .. }
        | LogEvent::PluginRevert { tick, .. }
        | LogEvent::Params { tick, .. }
        | LogEvent::Control { tick, .. }
        | LogEvent::Fault { tick, .. }
        | LogEvent::Link { tick, .. }
        | LogEvent::Mission { tick, .. } => *tick,
    }
}

struct Mcap {
    w: mcap::Writer<BufWriter<File>>,
    path: std::path::PathBuf,
    state_schema: u16,
    command_schema: u16,
    tick_channel: u16,
    event_channel: u16,
    drones: HashMap<u32, (u16, u16)>,
    sequence: u32,
    summary: ExportSummary,
}

impl Mcap {
    fn write(&mut self, channel: u16, stamp_ns: u64, value: &Value) -> Result<(), LogError> {
        let data = serde_json::to_vec(value).map_err(|e| export_err(&self.path, e))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time: stamp_ns,
                    publish_time: stamp_ns,
                },
                &data,
            )
            .map_err(|e| export_err(&self.path, e))?;
        self.summary.rows += 1;
        Ok(())
    }

    fn drone_channels(&mut self, id: u32) -> Result<(u16, u16), LogError> {
        if let Some(c) = self.drones.get(&id) {
            return Ok(*c);
        }
        let meta = BTreeMap::new();
        let p = &self.path;
        let s = self
            .w
            .add_channel(
                self.state_schema,
                &format!("/drone/{id}/state"),
                "json",
                &meta,
            )
            .map_err(|e| export_err(p, e))?;
        let c = self
            .w
            .add_channel(
                self.command_schema,
                &format!("/drone/{id}/command"),
                "json",
                &meta,
            )
            .map_err(|e| export_err(p, e))?;
        self.drones.insert(id, (s, c));
        Ok((s, c))
    }

    fn event(&mut self, e: &LogEvent, stamp_ns: u64) -> Result<(), LogError> {
        let v = serde_json::to_value(e).map_err(|err| export_err(&self.path, err))?;
        let ch = self.event_channel;
        self.write(ch, stamp_ns, &v)?;
        self.summary.events += 1;
        Ok(())
    }

    fn tick(&mut self, rec: &TickRecord) -> Result<(), LogError> {
        let t = rec.stamp_ns;
        let ch = self.tick_channel;
        self.write(
            ch,
            t,
            &json!({
                "tick": rec.tick,
                "time_s": rec.time_s,
                "dt_s": rec.dt_s,
                "stamp_ns": rec.stamp_ns,
                "lateness_ns": rec.lateness_ns,
                "duration_ns": rec.duration_ns,
                "plugin_generation": rec.plugin_generation,
                "events": rec.events,
                "rng_draws": rec.rng_draws,
                "n_drones": rec.n_drones,
                "plugin_ran": rec.plugin_ran,
            }),
        )?;
        for row in rec.drones() {
            let o = &row.observation;
            let (sc, cc) = self.drone_channels(o.id)?;
            self.write(
                sc,
                t,
                &json!({
                    "tick": rec.tick,
                    "drone": o.id,
                    "flags": o.flags,
                    "bridge_flags": row.bridge_flags,
                    "battery_frac": row.battery_frac,
                    "mode": row.mode,
                    "in_plugin": row_in_plugin(row),
                    "pose_age_s": row.pose_age_s,
                    "position_m": o.position_m,
                    "velocity_mps": o.velocity_mps,
                    "acceleration_mps2": o.acceleration_mps2,
                    "attitude_rad": o.attitude_rad,
                }),
            )?;
            let c = &row.plugin_command;
            let n = row.sent.kind.payload_len().unwrap_or(row.sent.values.len());
            self.write(
                cc,
                t,
                &json!({
                    "tick": rec.tick,
                    "drone": o.id,
                    "plugin_mode": c.mode.name(),
                    "plugin": {
                        "position_m": c.position_m,
                        "yaw_rad": c.yaw_rad,
                        "velocity_mps": c.velocity_mps,
                        "yaw_rate_radps": c.yaw_rate_radps,
                        "acceleration_mps2": c.acceleration_mps2,
                        "yaw_acceleration_radps2": c.yaw_acceleration_radps2,
                    },
                    "sent_kind": row.sent.kind.name(),
                    "sent_kind_id": row.sent.kind.0,
                    "sent_values": &row.sent.values[..n],
                    "safety_flags": row.safety_flags,
                }),
            )?;
        }
        self.summary.ticks += 1;
        Ok(())
    }
}

/// Writes the log at `log` as an MCAP file at `out` (uncompressed, chunked, indexed).
pub fn export_mcap(log: &Path, out: &Path) -> Result<ExportSummary, LogError> {
    let (header, mut events) = FlightLogReader::read_events(log)?;
    events.sort_by_key(event_tick);
    let (_, mut reader) = FlightLogReader::open(log)?;
    let file = File::create(out).map_err(|source| LogError::Io {
        path: out.to_path_buf(),
        op: "create",
        source,
    })?;
    let opts = mcap::WriteOptions::new()
        .compression(None)
        .profile("coflyers");
    let mut w = opts
        .create(BufWriter::new(file))
        .map_err(|e| export_err(out, e))?;
    let meta = BTreeMap::new();
    let err = |e: mcap::McapError| export_err(out, e);
    let tick_schema = w
        .add_schema(
            "coflyers.CommanderTick",
            "jsonschema",
            TICK_SCHEMA.as_bytes(),
        )
        .map_err(err)?;
    let state_schema = w
        .add_schema(
            "coflyers.DroneState",
            "jsonschema",
            state_schema().as_bytes(),
        )
        .map_err(err)?;
    let command_schema = w
        .add_schema(
            "coflyers.DroneCommand",
            "jsonschema",
            command_schema().as_bytes(),
        )
        .map_err(err)?;
    let event_schema = w
        .add_schema("coflyers.LogEvent", "jsonschema", EVENT_SCHEMA.as_bytes())
        .map_err(err)?;
    let tick_channel = w
        .add_channel(tick_schema, "/commander/tick", "json", &meta)
        .map_err(err)?;
    let event_channel = w
        .add_channel(event_schema, "/commander/events", "json", &meta)
        .map_err(err)?;
    let mut m = Mcap {
        w,
        path: out.to_path_buf(),
        state_schema,
        command_schema,
        tick_channel,
        event_channel,
        drones: HashMap::new(),
        sequence: 0,
        summary: ExportSummary::default(),
    };
    let mut next_event = 0usize;
    let mut last_stamp = header.created_ns;
    while let Some(frame) = reader.next_frame()? {
        let Frame::Tick(rec) = frame else { continue };
        while next_event < events.len() && event_tick(&events[next_event]) <= rec.tick {
            m.event(&events[next_event], rec.stamp_ns)?;
            next_event += 1;
        }
        m.tick(rec)?;
        last_stamp = rec.stamp_ns;
    }
    for e in &events[next_event..] {
        m.event(e, last_stamp)?;
    }
    m.w.finish().map_err(|e| export_err(out, e))?;
    m.summary.torn_tail = reader.torn_tail();
    Ok(m.summary)
}
