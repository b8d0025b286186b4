//! The HTTP API: the token rule on every route, the embedded page, scenario forms, refusals,
//! a run streamed to its end, pause / stop, the dragged PSO target, XML uploads.

use serde_json::{Value, json};

use super::common::{events_until, events_until_match, get, post, request, studio};
use coflyers_studio::StudioConfig;

const TOKEN: &str = "test-token-0123456789";

fn shipped(name: &str) -> Value {
    json!({"kind": "shipped", "name": name})
}

#[test]
fn a_non_loopback_bind_needs_a_token() {
    let mut c = StudioConfig {
        bind: "0.0.0.0:8470".parse().unwrap(),
        token: None,
        configs_dir: ".".into(),
        runs_dir: ".".into(),
    };
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("0.0.0.0:8470") && e.contains("token"), "{e}");
    c.token = Some("short".into());
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("16 characters")
    );
    c.token = Some(TOKEN.into());
    c.validate().unwrap();
    let t = coflyers_studio::config::generate_token().unwrap();
    assert_eq!(t.len(), 32);
    assert_ne!(t, coflyers_studio::config::generate_token().unwrap());
}

#[test]
fn every_route_refuses_a_request_without_the_token() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(Some(TOKEN), runs.path());
    let a = s.addr();
    for path in [
        "/",
        "/app.js",
        "/api/info",
        "/api/scenarios",
        "/api/runs",
        "/api/sim/events",
        "/api/flight/x/status",
    ] {
        assert_eq!(get(a, path).status, 401, "{path} without a token");
        assert_eq!(
            request(
                a,
                "GET",
                path,
                &[("Authorization", "Bearer wrong-token-0123456789")],
                None
            )
            .status,
            401,
            "{path}"
        );
        assert_eq!(
            get(a, &format!("{path}?token=nearly-{TOKEN}")).status,
            401,
            "{path}"
        );
    }
    let r = post(a, "/api/sim/start", &json!({"source": shipped("pso.toml")}));
    assert_eq!(r.status, 401);
    let bearer = format!("Bearer {TOKEN}");
    assert_eq!(
        request(a, "GET", "/api/info", &[("Authorization", &bearer)], None).status,
        200
    );
    let page = get(a, &format!("/?token={TOKEN}"));
    assert_eq!(page.status, 200);
    assert!(page.text().contains("<canvas id=\"top\""));
    assert!(s.url().ends_with(&format!("/?token={TOKEN}")));
}

#[test]
fn the_page_and_its_scripts_come_from_the_binary_without_any_external_url() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    for (path, mime) in [
        ("/", "text/html"),
        ("/app.js", "text/javascript"),
        ("/views.js", "text/javascript"),
        ("/style.css", "text/css"),
    ] {
        let r = get(s.addr(), path);
        assert_eq!(r.status, 200, "{path}");
        assert!(
            r.headers
                .to_ascii_lowercase()
                .contains(&format!("content-type: {mime}")),
            "{path}: {}",
            r.headers
        );
        let t = r.text();
        assert!(t.len() > 500, "{path} is empty");
        assert!(
            !t.contains("http://") && !t.contains("https://") && !t.contains("//cdn"),
            "{path} loads something from outside"
        );
    }
}

#[test]
fn shipped_scenarios_and_their_forms() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    let list = get(s.addr(), "/api/scenarios").json();
    let files: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["file"].as_str().unwrap())
        .collect();
    assert!(
        files.contains(&"pso.toml") && files.contains(&"vasarhelyi.toml"),
        "{files:?}"
    );
    assert!(
        !files.contains(&"fleet_sim16.toml"),
        "a fleet file is not a scenario: {files:?}"
    );
    let f = post(
        s.addr(),
        "/api/scenario/form",
        &json!({"source": shipped("pso.toml")}),
    )
    .json();
    assert_eq!(f["algorithm"], "pso");
    assert_eq!(f["scenario"]["number"], 100);
    let fields = f["fields"].as_array().unwrap();
    let field = |k: &str| {
        fields
            .iter()
            .find(|x| x["key"] == k)
            .unwrap_or_else(|| panic!("no field {k}"))
    };
    let c = field("swarm.pso.c_local");
    assert_eq!(
        (
            c["unit"].as_str(),
            c["lower"].as_f64(),
            c["upper"].as_f64(),
            c["default"].as_f64()
        ),
        (Some("1/s"), Some(0.0), Some(100.0), Some(0.5))
    );
    assert_eq!(field("number")["value"], "100");
    assert_eq!(
        field("map.x_range")["value"]
            .as_str()
            .unwrap()
            .replace(' ', ""),
        "[0,10]"
    );
    assert_eq!(field("map.activate")["kind"], "bool");
    // Switching the plugin lists the other plugin's parameters.
    let f = post(s.addr(), "/api/scenario/form", &json!({"source": shipped("pso.toml"), "set": [{"key": "swarm_algorithm_type", "value": "vasarhelyi"}]})).json();
    let keys: Vec<&str> = f["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["key"].as_str().unwrap())
        .collect();
    assert!(
        keys.contains(&"swarm.vasarhelyi.v_flock") && !keys.contains(&"swarm.pso.c_local"),
        "{keys:?}"
    );
}

#[test]
fn bad_values_are_refused_with_the_loaders_message() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    let start = |set: Value| {
        post(
            s.addr(),
            "/api/sim/start",
            &json!({"source": shipped("pso.toml"), "set": set}),
        )
    };
    let r = start(json!([{"key": "swarm.pso.c_local", "value": "1000"}]));
    assert_eq!(r.status, 400);
    let e = r.json()["error"].as_str().unwrap().to_string();
    assert!(
        e.contains("pso.toml")
            && e.contains("swarm.pso.c_local")
            && e.contains("1000 is outside the declared range [0, 100]"),
        "{e}"
    );
    let r = start(json!([{"key": "swarm.pso.nope", "value": "1"}]));
    assert_eq!(r.status, 400);
    assert!(
        r.json()["error"].as_str().unwrap().contains("nope"),
        "{}",
        r.text()
    );
    let r = start(json!([{"key": "number", "value": "-3"}]));
    assert_eq!(r.status, 400, "{}", r.text());
    // Nothing was started by a refused request.
    assert_eq!(
        post(s.addr(), "/api/sim/control", &json!({"action": "stop"})).status,
        409
    );
    // No path out of the configs directory, nor out of the runs directory.
    for name in ["../Cargo.toml", "/etc/passwd", "..", "a/b.toml"] {
        let r = post(
            s.addr(),
            "/api/scenario/form",
            &json!({"source": shipped(name)}),
        );
        assert_eq!(r.status, 400, "{name}: {}", r.text());
    }
    assert_eq!(
        get(s.addr(), "/api/runs/..%2F..%2Fetc/file/passwd.txt").status,
        404
    );
    assert_eq!(get(s.addr(), "/api/flight/..%2Ftmp/status").status, 502);
}

/// Starts a short vasarhelyi run as fast as possible and reads it to the end.
#[test]
fn a_run_streams_frames_and_metrics_to_its_run_directory() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    let set = json!([{"key": "number", "value": "6"}, {"key": "time_max", "value": "4"}]);
    let r = post(
        s.addr(),
        "/api/sim/start",
        &json!({"source": shipped("vasarhelyi.toml"), "set": set, "speed": 0}),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    let ev = events_until(s.addr(), "/api/sim/events", "end");
    let scene = &ev.iter().find(|(n, _)| n == "scene").expect("a scene").1;
    assert_eq!(scene["number"], 6);
    let names = scene["metric_names"].as_array().unwrap().len();
    assert!(names > 0);
    let frames: Vec<&Value> = ev
        .iter()
        .filter(|(n, _)| n == "frame")
        .map(|(_, v)| v)
        .collect();
    assert!(!frames.is_empty());
    let mut rows = 0;
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f["positions_m"].as_array().unwrap().len(), 18);
        rows += f["metrics"].as_array().unwrap().len();
        if k > 0 {
            assert!(f["t_s"].as_f64() >= frames[k - 1]["t_s"].as_f64());
        }
    }
    // A late subscriber's replay ("metrics") plus the frames' rows hold every upper step once.
    let replayed: usize = ev
        .iter()
        .filter(|(n, _)| n == "metrics")
        .map(|(_, v)| v.as_array().unwrap().len())
        .sum();
    let end = &ev.last().unwrap().1;
    assert_eq!(end["state"], "completed");
    assert_eq!(frames.last().unwrap()["t_s"].as_f64(), Some(4.0));
    let run = end["run"].as_str().unwrap();
    let entry = get(s.addr(), &format!("/api/runs/{run}")).json();
    let upper = entry["summary"]["upper_steps"].as_u64().unwrap() as usize;
    assert_eq!(rows + replayed, upper, "every metric row arrives once");
    let files: Vec<&str> = entry["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert!(
        files.contains(&"top_view.png") && files.contains(&"metrics.png"),
        "{files:?}"
    );
    let png = get(s.addr(), &format!("/api/runs/{run}/file/top_view.png"));
    assert_eq!(png.status, 200);
    assert!(png.body.starts_with(b"\x89PNG"));
    let listed = get(s.addr(), "/api/runs").json();
    assert_eq!(listed[0]["name"], run);
    // The stream of a finished run replays it whole to a new subscriber.
    let again = events_until(s.addr(), "/api/sim/events", "end");
    assert_eq!(again.last().unwrap().1["run"], run);
}

#[test]
fn pause_and_stop_end_a_paced_run_early_and_the_pso_target_follows_the_mouse() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    let set = json!([{"key": "number", "value": "10"}]);
    let r = post(
        s.addr(),
        "/api/sim/start",
        &json!({"source": shipped("pso.toml"), "set": set, "speed": 2}),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    let first = events_until(s.addr(), "/api/sim/events", "frame");
    let scene = &first.iter().find(|(n, _)| n == "scene").unwrap().1;
    let target = scene["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["id"] == 0)
        .expect("the target");
    assert_eq!(target["position_m"], json!([5.0, 5.0, 0.0]));
    assert_eq!(
        post(
            s.addr(),
            "/api/sim/target",
            &json!({"x_m": 2.0, "y_m": 8.5})
        )
        .status,
        200
    );
    // Frames until one reports the target moved there.
    let has_move =
        |n: &str, v: &Value| n == "frame" && v["moved"][0]["position_m"][0].as_f64() == Some(2.0);
    let ev = events_until_match(s.addr(), "/api/sim/events", &has_move);
    let moved = ev.last().unwrap().1["moved"][0].clone();
    assert_eq!(moved["position_m"], json!([2.0, 8.5, 0.0]));
    let faces = moved["faces"].as_array().unwrap();
    let mean_x: f64 =
        faces.chunks(3).map(|v| v[0].as_f64().unwrap()).sum::<f64>() / (faces.len() / 3) as f64;
    assert!(
        (mean_x - 2.0).abs() < 0.6,
        "the mesh moved with the target: mean x {mean_x}"
    );
    assert_eq!(
        post(s.addr(), "/api/sim/control", &json!({"action": "pause"})).status,
        200
    );
    assert_eq!(
        post(s.addr(), "/api/sim/control", &json!({"action": "resume"})).status,
        200
    );
    assert_eq!(
        post(s.addr(), "/api/sim/control", &json!({"action": "fly"})).status,
        400
    );
    assert_eq!(
        post(s.addr(), "/api/sim/control", &json!({"action": "stop"})).status,
        200
    );
    let ev = events_until(s.addr(), "/api/sim/events", "end");
    let end = &ev.last().unwrap().1;
    assert_eq!(end["state"], "stopped");
    assert!(end["t_s"].as_f64().unwrap() < 401.0);
    assert!(
        runs.path()
            .join(end["run"].as_str().unwrap())
            .join("summary.json")
            .is_file()
    );
}

const XML: &str = r#"<CoFlyers>
    <number value="3"/>
    <time_max value="1"/>
    <sample_time_motion value="0.1"/>
    <sample_time_control_upper value="0.1"/>
    <sample_time_control_bottom value="0.1"/>
    <motion_model_type value="'point_mass'"/>
    <swarm_algorithm_type value="'Vasarhelyi'"/>
    <evaluation_metric_type value="'evaluation_0'"/>
    <position__ value="[0 1 2; 0 0 0; 1 1 1]"/>
    <swarm><Vasarhelyi><v_flock value="0.5"/></Vasarhelyi></swarm>
    <motion><point_mass><v_max value="2"/></point_mass></motion>
    <evaluation><evaluation_0><r_coll value="0.3"/></evaluation_0></evaluation>
    <map><x_range value="-5;5"/><y_range value="-5;5"/><z_range value="0;2"/></map>
</CoFlyers>
"#;

#[test]
fn an_uploaded_coflyers_xml_goes_through_the_importer() {
    let runs = tempfile::tempdir().unwrap();
    let s = studio(None, runs.path());
    let src = json!({"kind": "xml", "name": "parameters_tiny.xml", "text": XML});
    let f = post(s.addr(), "/api/scenario/form", &json!({"source": src})).json();
    assert_eq!(f["algorithm"], "vasarhelyi", "{f}");
    assert_eq!(f["scenario"]["number"], 3);
    let v = f["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["key"] == "swarm.vasarhelyi.v_flock")
        .unwrap();
    assert_eq!(v["value"].as_str().unwrap().parse::<f64>().unwrap(), 0.5);
    let bad = json!({"kind": "xml", "name": "broken.xml", "text": "<CoFlyers><number value="});
    let r = post(s.addr(), "/api/scenario/form", &json!({"source": bad}));
    assert_eq!(r.status, 400);
    assert!(
        r.json()["error"].as_str().unwrap().contains("broken.xml"),
        "{}",
        r.text()
    );
    let r = post(
        s.addr(),
        "/api/sim/start",
        &json!({"source": src, "speed": 0}),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    let ev = events_until(s.addr(), "/api/sim/events", "end");
    assert_eq!(ev.last().unwrap().1["state"], "completed");
}
