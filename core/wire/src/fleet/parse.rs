//! Walking the parsed table into a [`FleetFile`], with every per-fleet check.

use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};

use super::error::FleetError;
use super::ids::{check_ids, parse_drone_list};
use super::spans::Doc;
use super::{
    AngleUnit, BatteryUnit, BridgeKind, CommanderSection, EntryOrigin, FleetEntry, FleetFile,
    LinkSpec,
};
use crate::message::MAX_DRONE_ID;

const COMMON_KEYS: &[&str] = &["name", "bridge", "link", "drones", "bridge_options"];
const UDP_KEYS: &[&str] = &["commander_addr", "bridge_addr", "key_file"];
const COFLYERS_KEYS: &[&str] = &[
    "local_ip",
    "peer_ips",
    "state_base_port",
    "battery_base_port",
    "angles",
    "battery",
    "battery_empty_v",
    "battery_full_v",
];

/// The whole file.
pub(crate) fn fleet_file(doc: &Doc, origin: &Path) -> Result<FleetFile, FleetError> {
    let root = Cx {
        doc,
        prefix: String::new(),
    };
    root.only_keys(&doc.table, &["commander", "fleet"])?;
    let commander = match doc.table.get("commander") {
        None => CommanderSection::default(),
        Some(v) => {
            let t = root.table(v, "commander")?;
            let cx = root.child("commander");
            cx.only_keys(t, &["name"])?;
            let name = cx.opt_str(t, "name")?;
            if let Some(name) = name {
                cx.check_name(name, "name")?;
            }
            CommanderSection {
                name: name.map(str::to_string),
            }
        }
    };
    let Some(fleets) = doc.table.get("fleet") else {
        return Err(FleetError::Missing {
            place: doc.place("fleet"),
            why: "a fleet file needs at least one [[fleet]] table".into(),
        });
    };
    let toml::Value::Array(items) = fleets else {
        return Err(root.type_error("fleet", "an array of tables ([[fleet]])", fleets));
    };
    if items.is_empty() {
        return Err(FleetError::invalid(
            doc.place("fleet"),
            "a fleet file needs at least one [[fleet]] table",
        ));
    }
    let fleets = items
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let key = format!("fleet[{i}]");
            let t = root.table(item, &key)?;
            entry(&root.child(&key), t, i)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(FleetFile {
        origin: origin.to_path_buf(),
        commander,
        fleets,
    })
}

/// One `[[fleet]]` table.
fn entry(cx: &Cx<'_>, t: &toml::Table, index: usize) -> Result<FleetEntry, FleetError> {
    let name = cx.req_str(t, "name")?;
    cx.check_name(name, "name")?;
    let bridge = match cx.req_str(t, "bridge")? {
        "sim" => BridgeKind::Sim,
        "tello" => BridgeKind::Tello,
        "px4" => BridgeKind::Px4,
        "coflyers" => BridgeKind::Coflyers,
        "crazyflie" => BridgeKind::Crazyflie,
        other => {
            return Err(cx.invalid(
                "bridge",
                format!(
                    "unknown bridge `{other}` (expected sim, tello, px4, crazyflie or coflyers)"
                ),
            ));
        }
    };
    let link_name = cx.req_str(t, "link")?;
    let link_keys = match link_name {
        "iceoryx2" => &[][..],
        "udp" => UDP_KEYS,
        "coflyers-udp" => COFLYERS_KEYS,
        other => {
            return Err(cx.invalid(
                "link",
                format!("unknown link `{other}` (expected iceoryx2, udp or coflyers-udp)"),
            ));
        }
    };
    for key in t.keys() {
        if COMMON_KEYS.contains(&key.as_str()) || link_keys.contains(&key.as_str()) {
            continue;
        }
        let belongs = if UDP_KEYS.contains(&key.as_str()) {
            Some("udp")
        } else if COFLYERS_KEYS.contains(&key.as_str()) {
            Some("coflyers-udp")
        } else {
            None
        };
        let expected = match belongs {
            Some(owner) => format!(
                "`{key}` belongs to link = \"{owner}\", but this fleet's link is \"{link_name}\""
            ),
            None => {
                let mut known: Vec<&str> = COMMON_KEYS.to_vec();
                known.extend_from_slice(link_keys);
                format!("expected one of {}", known.join(", "))
            }
        };
        return Err(FleetError::UnknownKey {
            place: cx.place(key),
            expected,
        });
    }
    let drones = drones(cx, t)?;
    if bridge == BridgeKind::Coflyers && link_name != "coflyers-udp" {
        return Err(cx.invalid(
            "link",
            format!(
                "an unmodified CoFlyers bridge speaks only link = \"coflyers-udp\", not \"{link_name}\""
            ),
        ));
    }
    let link = match link_name {
        "udp" => udp(cx, t)?,
        "coflyers-udp" => coflyers_udp(cx, t, &drones)?,
        _ => LinkSpec::Iceoryx2,
    };
    let bridge_options = match t.get("bridge_options") {
        None => toml::Table::new(),
        Some(v) => cx.table(v, "bridge_options")?.clone(),
    };
    let prefix = format!("{}.", cx.prefix);
    let lines = cx
        .doc
        .lines
        .iter()
        .filter_map(|(k, &line)| k.strip_prefix(&prefix).map(|k| (k.to_string(), line)))
        .collect();
    Ok(FleetEntry {
        name: name.to_string(),
        bridge,
        link,
        drones,
        bridge_options,
        origin: EntryOrigin {
            source: cx.doc.label.clone(),
            index,
            lines,
            line: cx.doc.line(&cx.prefix),
        },
    })
}

fn drones(cx: &Cx<'_>, t: &toml::Table) -> Result<Vec<u32>, FleetError> {
    let Some(v) = t.get("drones") else {
        return Err(cx.missing("drones", "e.g. drones = \"0-4\""));
    };
    let result = match v {
        toml::Value::String(s) => parse_drone_list(s),
        toml::Value::Array(items) => {
            let mut ids = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                match item.as_integer() {
                    Some(id) if (0..i64::from(MAX_DRONE_ID)).contains(&id) => ids.push(id as u32),
                    Some(id) => {
                        return Err(cx.invalid(
                            &format!("drones[{i}]"),
                            format!(
                                "drone id {id} is out of range (ids are 0..{})",
                                MAX_DRONE_ID - 1
                            ),
                        ));
                    }
                    None => {
                        return Err(cx.type_error(
                            &format!("drones[{i}]"),
                            "a non-negative integer",
                            item,
                        ));
                    }
                }
            }
            check_ids(ids)
        }
        other => {
            return Err(cx.type_error(
                "drones",
                "a string like \"0-4\" or \"0,2,5-7\", or an array of ids",
                other,
            ));
        }
    };
    result.map_err(|message| cx.invalid("drones", message))
}

fn udp(cx: &Cx<'_>, t: &toml::Table) -> Result<LinkSpec, FleetError> {
    let commander_addr = cx.socket_addr(t, "commander_addr")?;
    let bridge_addr = cx.socket_addr(t, "bridge_addr")?;
    if commander_addr == bridge_addr {
        return Err(cx.invalid(
            "bridge_addr",
            format!("the bridge and the commander cannot both use {bridge_addr}"),
        ));
    }
    let Some(key_file) = cx.opt_str(t, "key_file")? else {
        return Err(cx.missing(
            "key_file",
            "link = \"udp\" is authenticated: name the pre-shared key file",
        ));
    };
    if key_file.trim().is_empty() {
        return Err(cx.invalid("key_file", "empty path"));
    }
    Ok(LinkSpec::Udp {
        commander_addr,
        bridge_addr,
        key_file: PathBuf::from(key_file),
    })
}

fn coflyers_udp(cx: &Cx<'_>, t: &toml::Table, drones: &[u32]) -> Result<LinkSpec, FleetError> {
    let Some(local) = cx.opt_str(t, "local_ip")? else {
        return Err(cx.missing("local_ip", "the commander's own address"));
    };
    let local_ip = cx.ip(local, "local_ip")?;
    let Some(peers) = t.get("peer_ips") else {
        return Err(cx.missing("peer_ips", "the bridge's address, or one per drone"));
    };
    let toml::Value::Array(items) = peers else {
        return Err(cx.type_error("peer_ips", "an array of IP address strings", peers));
    };
    let mut peer_ips = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let key = format!("peer_ips[{i}]");
        let Some(s) = item.as_str() else {
            return Err(cx.type_error(&key, "an IP address string", item));
        };
        peer_ips.push(cx.ip(s, &key)?);
    }
    if peer_ips.len() != 1 && peer_ips.len() != drones.len() {
        return Err(cx.invalid(
            "peer_ips",
            format!(
                "{} addresses for {} drones (give one for all, or one per drone)",
                peer_ips.len(),
                drones.len()
            ),
        ));
    }
    let max_id = drones.iter().copied().max().unwrap_or(0);
    let state_base_port = cx.base_port(t, "state_base_port", 21000, max_id, 1)?;
    let battery_base_port = cx.base_port(t, "battery_base_port", 20000, max_id, 0)?;
    let angles = match cx.opt_str(t, "angles")? {
        None => {
            return Err(cx.missing(
                "angles",
                "\"radians\" (PX4, Crazyswarm) or \"degrees\" (Tello)",
            ));
        }
        Some("radians") => AngleUnit::Radians,
        Some("degrees") => AngleUnit::Degrees,
        Some(other) => {
            return Err(cx.invalid(
                "angles",
                format!("unknown angle unit `{other}` (expected radians or degrees)"),
            ));
        }
    };
    let volts_key = |key: &str| -> Result<Option<f64>, FleetError> {
        match t.get(key) {
            None => Ok(None),
            Some(v) => match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
                Some(x) if x.is_finite() && x >= 0.0 => Ok(Some(x)),
                Some(x) => Err(cx.invalid(key, format!("{x} is not a voltage"))),
                None => Err(cx.type_error(key, "a number (volts)", v)),
            },
        }
    };
    let empty_v = volts_key("battery_empty_v")?;
    let full_v = volts_key("battery_full_v")?;
    let battery = match cx.opt_str(t, "battery")? {
        None => {
            return Err(cx.missing(
                "battery",
                "\"fraction\", \"percent\" (Tello), \"volts\" (PX4) or \"ignore\"",
            ));
        }
        Some("fraction") => BatteryUnit::Fraction,
        Some("percent") => BatteryUnit::Percent,
        Some("ignore") => BatteryUnit::Ignore,
        Some("volts") => {
            let Some(empty_v) = empty_v else {
                return Err(cx.missing("battery_empty_v", "battery = \"volts\" needs it"));
            };
            let Some(full_v) = full_v else {
                return Err(cx.missing("battery_full_v", "battery = \"volts\" needs it"));
            };
            if full_v <= empty_v {
                return Err(cx.invalid(
                    "battery_full_v",
                    format!("{full_v} V must be above battery_empty_v = {empty_v} V"),
                ));
            }
            BatteryUnit::Volts { empty_v, full_v }
        }
        Some(other) => {
            return Err(cx.invalid(
                "battery",
                format!(
                    "unknown battery unit `{other}` (expected fraction, percent, volts or ignore)"
                ),
            ));
        }
    };
    if !matches!(battery, BatteryUnit::Volts { .. }) {
        for key in ["battery_empty_v", "battery_full_v"] {
            if t.contains_key(key) {
                return Err(FleetError::UnknownKey {
                    place: cx.place(key),
                    expected: "only used with battery = \"volts\"".into(),
                });
            }
        }
    }
    Ok(LinkSpec::CoflyersUdp {
        local_ip,
        peer_ips,
        state_base_port,
        battery_base_port,
        angles,
        battery,
    })
}

/// Reading one table of the document, with places relative to `prefix`.
struct Cx<'a> {
    doc: &'a Doc,
    prefix: String,
}

impl Cx<'_> {
    fn key(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.prefix)
        }
    }

    fn child(&self, key: &str) -> Self {
        Cx {
            doc: self.doc,
            prefix: self.key(key),
        }
    }

    fn place(&self, key: &str) -> super::Place {
        self.doc.place(&self.key(key))
    }

    fn invalid(&self, key: &str, message: impl Into<String>) -> FleetError {
        FleetError::invalid(self.place(key), message)
    }

    fn missing(&self, key: &str, why: &str) -> FleetError {
        FleetError::Missing {
            place: self.place(key),
            why: why.to_string(),
        }
    }

    fn type_error(&self, key: &str, expected: &str, found: &toml::Value) -> FleetError {
        FleetError::Type {
            place: self.place(key),
            expected: expected.to_string(),
            found: describe(found),
        }
    }

    fn only_keys(&self, t: &toml::Table, known: &[&str]) -> Result<(), FleetError> {
        match t.keys().find(|k| !known.contains(&k.as_str())) {
            None => Ok(()),
            Some(k) => Err(FleetError::UnknownKey {
                place: self.place(k),
                expected: format!("expected one of {}", known.join(", ")),
            }),
        }
    }

    fn table<'v>(&self, v: &'v toml::Value, key: &str) -> Result<&'v toml::Table, FleetError> {
        v.as_table()
            .ok_or_else(|| self.type_error(key, "a table", v))
    }

    fn opt_str<'t>(&self, t: &'t toml::Table, key: &str) -> Result<Option<&'t str>, FleetError> {
        match t.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(self.type_error(key, "a string", v)),
        }
    }

    fn req_str<'t>(&self, t: &'t toml::Table, key: &str) -> Result<&'t str, FleetError> {
        self.opt_str(t, key)?.ok_or_else(|| self.missing(key, ""))
    }

    /// Names become iceoryx2 service and socket names: keep them plain.
    fn check_name(&self, name: &str, key: &str) -> Result<(), FleetError> {
        let ok = !name.is_empty()
            && name.len() <= 64
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok {
            Ok(())
        } else {
            Err(self.invalid(
                key,
                format!(
                    "bad name `{name}` (1 to 64 letters, digits, `_` or `-`: it names services and sockets)"
                ),
            ))
        }
    }

    fn ip(&self, text: &str, key: &str) -> Result<IpAddr, FleetError> {
        let ip: IpAddr = text
            .trim()
            .parse()
            .map_err(|_| self.invalid(key, format!("`{text}` is not an IP address")))?;
        check_unicast(ip).map_err(|m| self.invalid(key, m))?;
        Ok(ip)
    }

    fn socket_addr(&self, t: &toml::Table, key: &str) -> Result<SocketAddr, FleetError> {
        let Some(text) = self.opt_str(t, key)? else {
            return Err(self.missing(key, "an address like \"127.0.0.1:24000\""));
        };
        let addr: SocketAddr = text.trim().parse().map_err(|_| {
            self.invalid(
                key,
                format!("`{text}` is not an address like \"127.0.0.1:24000\" or \"[::1]:24000\""),
            )
        })?;
        check_unicast(addr.ip()).map_err(|m| self.invalid(key, m))?;
        if addr.port() == 0 {
            return Err(self.invalid(key, "port 0 is not allowed (the peer must know the port)"));
        }
        Ok(addr)
    }

    /// A base port: drone `max_id` needs `base + 2·max_id + extra` ≤ 65535.
    fn base_port(
        &self,
        t: &toml::Table,
        key: &str,
        default: u16,
        max_id: u32,
        extra: u32,
    ) -> Result<u16, FleetError> {
        let base = match t.get(key) {
            None => default,
            Some(v) => match v.as_integer() {
                Some(p) if (1..=65535).contains(&p) => p as u16,
                Some(p) => return Err(self.invalid(key, format!("{p} is not a port (1..65535)"))),
                None => return Err(self.type_error(key, "a port number", v)),
            },
        };
        let top = u32::from(base) + 2 * max_id + extra;
        if top > 65535 {
            return Err(self.invalid(
                key,
                format!("drone {max_id} would need port {top}, above 65535"),
            ));
        }
        Ok(base)
    }
}

/// Sockets bind to and send to these addresses: refuse the wildcard, broadcast and multicast
/// (the original's SO_BROADCAST everywhere, spec §7.20).
fn check_unicast(ip: IpAddr) -> Result<(), String> {
    let bad = match ip {
        IpAddr::V4(v4) if v4.is_broadcast() => Some("the broadcast address"),
        _ if ip.is_unspecified() => Some("the wildcard address (name an interface)"),
        _ if ip.is_multicast() => Some("a multicast address"),
        _ => None,
    };
    match bad {
        Some(what) => Err(format!("{ip} is {what}, not allowed here")),
        None => Ok(()),
    }
}

/// `an integer 5`, `a string "x"`, `a table`.
fn describe(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("a string {s:?}"),
        toml::Value::Integer(i) => format!("an integer {i}"),
        toml::Value::Float(x) => format!("a float {x}"),
        toml::Value::Boolean(b) => format!("a boolean {b}"),
        toml::Value::Datetime(d) => format!("a datetime {d}"),
        toml::Value::Array(_) => "an array".into(),
        toml::Value::Table(_) => "a table".into(),
    }
}
