//! The HTTP routes: the embedded page, the JSON API and the event stream.

use std::convert::Infallible;
use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{DefaultBodyLimit, Path as UrlPath, Query, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use serde_json::{Value, json};

use crate::backend::Backend;
use crate::config::StudioConfig;
use crate::scenarios::{self, SetValue, Source};
use crate::sim_run::{self, Hub};
use crate::{flight, form, render, runs};

/// Shared by every handler.
#[derive(Clone)]
pub struct AppState {
    pub config: Arc<StudioConfig>,
    pub backend: Arc<dyn Backend>,
    pub hub: Arc<Hub>,
}

const INDEX_HTML: &str = include_str!("assets/index.html");
const APP_JS: &str = include_str!("assets/app.js");
const VIEWS_JS: &str = include_str!("assets/views.js");
const STYLE_CSS: &str = include_str!("assets/style.css");

/// The router, with the token check in front of every route.
pub fn router(state: AppState) -> Router {
    let token = state.config.token.as_deref().map(Arc::<str>::from);
    Router::new()
        .route(
            "/",
            get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }),
        )
        .route(
            "/app.js",
            get(|| async { asset("text/javascript", APP_JS) }),
        )
        .route(
            "/views.js",
            get(|| async { asset("text/javascript", VIEWS_JS) }),
        )
        .route("/style.css", get(|| async { asset("text/css", STYLE_CSS) }))
        .route("/api/info", get(info))
        .route("/api/scenarios", get(shipped))
        .route("/api/scenario/form", post(scenario_form))
        .route("/api/sim/start", post(sim_start))
        .route("/api/sim/control", post(sim_control))
        .route("/api/sim/target", post(sim_target))
        .route("/api/sim/events", get(sim_events))
        .route("/api/runs", get(runs_list))
        .route("/api/runs/{name}", get(run_entry))
        .route("/api/runs/{name}/file/{file}", get(run_file))
        .route("/api/runs/{name}/render", post(run_render))
        .route("/api/flight/{name}/status", get(flight_status))
        .route("/api/flight/{name}", post(flight_send))
        .layer(DefaultBodyLimit::max(
            scenarios::MAX_UPLOAD_BYTES * 2 + 65536,
        ))
        .layer(axum::middleware::from_fn_with_state(
            token,
            crate::auth::require_token,
        ))
        .with_state(state)
}

fn asset(mime: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, mime),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// A 4xx with `{"error": message}`.
fn refuse(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({"error": message.into()}))).into_response()
}

fn bad(message: impl Into<String>) -> Response {
    refuse(StatusCode::BAD_REQUEST, message)
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Response> {
    tokio::task::spawn_blocking(f).await.map_err(|e| {
        refuse(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("worker failed: {e}"),
        )
    })
}

async fn info(State(s): State<AppState>) -> Response {
    let backend = Arc::clone(&s.backend);
    let plugins = match blocking(move || backend.plugins()).await {
        Ok(p) => p,
        Err(r) => return r,
    };
    Json(json!({
        "plugins": plugins,
        "configs_dir": s.config.configs_dir.display().to_string(),
        "runs_dir": s.config.runs_dir.display().to_string(),
        "version": env!("CARGO_PKG_VERSION"),
    }))
    .into_response()
}

async fn shipped(State(s): State<AppState>) -> Response {
    let dir = s.config.configs_dir.clone();
    match blocking(move || scenarios::list_shipped(&dir)).await {
        Ok(list) => Json(list).into_response(),
        Err(r) => r,
    }
}

/// A scenario source with the form's values.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WithValues {
    source: Source,
    #[serde(default)]
    set: Vec<SetValue>,
    /// Simulated seconds per wall second (0: as fast as possible).
    #[serde(default)]
    speed: f64,
}

fn form_of(s: &AppState, req: &WithValues) -> Result<Value, String> {
    let plugins = s.backend.plugins();
    let text = scenarios::read(&req.source, &s.config.configs_dir, &plugins)?;
    let loaded = scenarios::load(&text, &req.set);
    let algorithm = match &loaded {
        Ok(sc) => sc.swarm_algorithm_type.clone(),
        Err(_) => req
            .set
            .iter()
            .rev()
            .find(|v| v.key == "swarm_algorithm_type")
            .map(|v| v.value.clone())
            .or_else(|| {
                text.text.parse::<toml::Table>().ok().and_then(|t| {
                    t.get("swarm_algorithm_type")
                        .and_then(|v| v.as_str())
                        .map(str::to_string)
                })
            })
            .unwrap_or_default(),
    };
    let plugin = plugins.iter().find(|p| p.name == algorithm);
    let fields = form::fields(&text.text, plugin)?;
    // A preview of the map (no run yet); a map that cannot be built shows nothing.
    let preview = loaded.as_ref().ok().and_then(|sc| {
        let map = coflyers_sim::map::Map::from_params(&sc.map).ok()?;
        Some(crate::events::scene_of(&map, sc, 0, &[]))
    });
    let summary = loaded.as_ref().ok().map(|sc| {
        json!({"name": sc.name, "number": sc.number, "algorithm": sc.swarm_algorithm_type,
               "time_max_s": sc.time_max})
    });
    Ok(json!({
        "label": text.label.display().to_string(), "fields": fields, "notes": text.notes,
        "plugins": plugins.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
        "algorithm": algorithm, "scenario": summary, "error": loaded.err(),
        "toml": text.text, "preview": preview,
    }))
}

async fn scenario_form(State(s): State<AppState>, Json(req): Json<WithValues>) -> Response {
    match blocking(move || form_of(&s, &req)).await {
        Ok(Ok(v)) => Json(v).into_response(),
        Ok(Err(e)) => bad(e),
        Err(r) => r,
    }
}

async fn sim_start(State(s): State<AppState>, Json(req): Json<WithValues>) -> Response {
    let result = blocking(move || {
        let text = scenarios::read(&req.source, &s.config.configs_dir, &s.backend.plugins())?;
        let scenario = scenarios::load(&text, &req.set)?;
        let id = s.hub.next_id();
        let run = sim_run::start(
            id,
            scenario,
            req.speed,
            Arc::clone(&s.backend),
            s.config.runs_dir.clone(),
        )?;
        s.hub.replace(run);
        Ok::<_, String>(id)
    })
    .await;
    match result {
        Ok(Ok(id)) => Json(json!({"run": id})).into_response(),
        Ok(Err(e)) => bad(e),
        Err(r) => r,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlReq {
    action: String,
    #[serde(default)]
    speed: Option<f64>,
}

async fn sim_control(State(s): State<AppState>, Json(req): Json<ControlReq>) -> Response {
    let Some(run) = s.hub.current() else {
        return refuse(StatusCode::CONFLICT, "no simulation is running");
    };
    match req.action.as_str() {
        "pause" => run.set_paused(true),
        "resume" => run.set_paused(false),
        "stop" => run.stop(),
        "speed" => run.set_speed(req.speed.unwrap_or(0.0)),
        other => {
            return bad(format!(
                "`{other}`: the actions are pause, resume, stop, speed"
            ));
        }
    }
    Json(json!({"run": run.id, "ended": run.ended()})).into_response()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetReq {
    x_m: f64,
    y_m: f64,
}

async fn sim_target(State(s): State<AppState>, Json(req): Json<TargetReq>) -> Response {
    let Some(run) = s.hub.current() else {
        return refuse(StatusCode::CONFLICT, "no simulation is running");
    };
    if !(req.x_m.is_finite() && req.y_m.is_finite()) {
        return bad("the target position must be finite");
    }
    run.move_target([req.x_m, req.y_m]);
    Json(json!({"run": run.id})).into_response()
}

fn sse_event(raw: &str) -> Event {
    let (name, data) = raw.split_once('\n').unwrap_or(("message", raw));
    Event::default().event(name).data(data)
}

async fn sim_events(State(s): State<AppState>) -> Response {
    let Some(run) = s.hub.current() else {
        return refuse(StatusCode::CONFLICT, "no simulation is running");
    };
    let (past, rx) = run.subscribe();
    let hello = format!("hello\n{}", json!({"run": run.id}));
    let mut past: std::collections::VecDeque<std::sync::Arc<str>> = past.into();
    past.push_front(hello.into());
    let stream = futures_util::stream::unfold((past, rx), |(mut past, mut rx)| async move {
        if let Some(e) = past.pop_front() {
            return Some((Ok::<_, Infallible>(sse_event(&e)), (past, rx)));
        }
        loop {
            match rx.recv().await {
                Ok(e) => return Some((Ok(sse_event(&e)), (past, rx))),
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
            }
        }
    });
    Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response()
}

async fn runs_list(State(s): State<AppState>) -> Response {
    let dir = s.config.runs_dir.clone();
    match blocking(move || runs::list(&dir)).await {
        Ok(l) => Json(l).into_response(),
        Err(r) => r,
    }
}

async fn run_entry(State(s): State<AppState>, UrlPath(name): UrlPath<String>) -> Response {
    match runs::entry(&s.config.runs_dir, &name) {
        Ok(e) => Json(e).into_response(),
        Err(e) => refuse(StatusCode::NOT_FOUND, e),
    }
}

fn mime_of(file: &str) -> &'static str {
    match file.rsplit_once('.').map(|(_, e)| e) {
        Some("png") => "image/png",
        Some("gif") => "image/gif",
        Some("json") => "application/json",
        Some("csv") => "text/csv",
        Some("toml") | Some("txt") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

async fn run_file(
    State(s): State<AppState>,
    UrlPath((name, file)): UrlPath<(String, String)>,
) -> Response {
    let path = match runs::run_file(&s.config.runs_dir, &name, &file) {
        Ok(p) => p,
        Err(e) => return refuse(StatusCode::NOT_FOUND, e),
    };
    match tokio::fs::read(&path).await {
        Ok(bytes) => {
            let disposition =
                if file.ends_with(".gif") || file.ends_with(".mcap") || file.ends_with(".csv") {
                    format!("inline; filename=\"{name}-{file}\"")
                } else {
                    "inline".into()
                };
            (
                [
                    (header::CONTENT_TYPE, mime_of(&file).to_string()),
                    (header::CONTENT_DISPOSITION, disposition),
                ],
                bytes,
            )
                .into_response()
        }
        Err(e) => refuse(StatusCode::NOT_FOUND, format!("{}: {e}", path.display())),
    }
}

#[derive(Deserialize)]
struct RenderQuery {
    #[serde(default)]
    view: Option<String>,
}

async fn run_render(
    State(s): State<AppState>,
    UrlPath(name): UrlPath<String>,
    Query(q): Query<RenderQuery>,
) -> Response {
    let dir = match runs::run_dir(&s.config.runs_dir, &name) {
        Ok(d) => d,
        Err(e) => return refuse(StatusCode::NOT_FOUND, e),
    };
    let view = match q.view.as_deref().unwrap_or("both").parse::<render::View>() {
        Ok(v) => v,
        Err(e) => return bad(e),
    };
    let result = blocking(move || {
        let opts = render::RenderOptions {
            view,
            ..render::RenderOptions::default()
        };
        let out = dir.join(render::DEFAULT_FILE);
        render::render_run(&dir, &out, &opts).map(|r| (out, r))
    })
    .await;
    match result {
        Ok(Ok((out, r))) => Json(json!({
            "file": out.file_name().map(|f| f.to_string_lossy().to_string()),
            "frames": r.frames, "width_px": r.width_px, "height_px": r.height_px,
        }))
        .into_response(),
        Ok(Err(e)) => bad(e.to_string()),
        Err(r) => r,
    }
}

async fn flight_status(UrlPath(name): UrlPath<String>) -> Response {
    match blocking(move || flight::status(&name)).await {
        Ok(Ok(st)) => Json(st).into_response(),
        Ok(Err(e)) => refuse(StatusCode::BAD_GATEWAY, e),
        Err(r) => r,
    }
}

async fn flight_send(
    UrlPath(name): UrlPath<String>,
    Json(req): Json<flight::FlightRequest>,
) -> Response {
    match blocking(move || flight::send(&name, &req)).await {
        Ok(Ok(v)) => Json(json!({"ok": true, "result": v})).into_response(),
        Ok(Err(e)) => refuse(StatusCode::BAD_GATEWAY, e),
        Err(r) => r,
    }
}
