//! The flight page's side: each call opens the commander's control socket and sends the same
//! request `coflyers ctl` sends (status, flight command, plugin swap, parameters).

use std::path::PathBuf;

use coflyers_commander::control::api::{Drones, FlightCommand, PluginRequest, Status};
use coflyers_commander::control::{ControlClient, default_socket_path};
use serde::Deserialize;

/// What the page asks of a commander.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum FlightRequest {
    Flight {
        command: FlightCommand,
        drones: Drones,
    },
    Swap(PluginRequest),
    SetParams {
        params: Vec<(String, f64)>,
    },
}

/// The socket of the commander called `name` (the fleet file's `[commander] name`); names are
/// `[A-Za-z0-9_-]`, at most 64 characters, so no path can be smuggled in.
pub fn socket_of(name: &str) -> Result<PathBuf, String> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if !ok {
        return Err(format!(
            "`{name}`: a commander name is 1–64 of A-Z, a-z, 0-9, `-`, `_`"
        ));
    }
    Ok(default_socket_path(name))
}

fn connect(name: &str) -> Result<ControlClient, String> {
    let socket = socket_of(name)?;
    ControlClient::connect(&socket)
        .map_err(|e| format!("{e} (is `coflyers fly` running with commander name `{name}`?)"))
}

/// The commander's live status.
pub fn status(name: &str) -> Result<Status, String> {
    connect(name)?.status().map_err(|e| e.to_string())
}

/// Sends one request; returns the swap's new generation, else `null`.
pub fn send(name: &str, request: &FlightRequest) -> Result<serde_json::Value, String> {
    let mut client = connect(name)?;
    match request {
        FlightRequest::Flight { command, drones } => client
            .flight(*command, drones)
            .map(|()| serde_json::Value::Null),
        FlightRequest::Swap(r) => client.swap(r).map(|g| serde_json::json!(g)),
        FlightRequest::SetParams { params } => {
            client.set_params(params).map(|()| serde_json::Value::Null)
        }
    }
    .map_err(|e| e.to_string())
}
