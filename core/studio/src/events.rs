//! The JSON a live view draws: the scene once, then frames.

use coflyers_abi::AgentObservation;
use coflyers_sim::map::Map;
use coflyers_sim::record::SceneTerrain;
use coflyers_sim::scenario::Scenario;
use coflyers_sim::world::World;
use serde_json::{Value, json};

/// Most faces sent for a scene (a finer mesh is thinned for drawing).
const MAX_SCENE_FACES: usize = 200_000;

/// Rounded to a millimetre for the wire (`None` for a non-finite value: JSON has no ∞).
pub fn mm(x: f64) -> Value {
    if x.is_finite() {
        json!((x * 1000.0).round() / 1000.0)
    } else {
        Value::Null
    }
}

fn faces_of(map: &Map, obstacle: usize, stride: usize) -> Vec<Value> {
    let o = &map.obstacles[obstacle];
    let first = o.first_face as usize;
    let faces = &map.faces[first..first + o.face_count as usize];
    let mut out = Vec::with_capacity(faces.len() / stride * 9 + 9);
    for f in faces.iter().step_by(stride) {
        for v in [f.a_m, f.b_m, f.c_m] {
            out.extend(v.iter().map(|&c| mm(c)));
        }
    }
    out
}

fn terrain_json(t: &SceneTerrain) -> Value {
    json!({
        "rows": t.rows, "cols": t.cols,
        "heights_m": t.heights_m.iter().map(|&h| mm(h)).collect::<Vec<_>>(),
        "first_cell_m": t.first_cell_m, "cell_m": t.cell_m,
    })
}

/// The obstacles (not the range walls) with their faces, arena, terrain and run facts.
pub fn scene(world: &World) -> Value {
    scene_of(
        world.map(),
        world.scenario(),
        world.total_steps(),
        &world.metrics().names,
    )
}

/// The same for a map built from a scenario before any run (the form's preview).
pub fn scene_of(map: &Map, s: &Scenario, total_steps: u64, metric_names: &[String]) -> Value {
    let total: usize = map.faces.len();
    let stride = total.div_ceil(MAX_SCENE_FACES).max(1);
    let obstacles: Vec<Value> = map
        .obstacles
        .iter()
        .enumerate()
        .filter(|(_, o)| o.id != coflyers_sim::map::WALL_ID)
        .map(|(k, o)| {
            json!({"index": k, "id": o.id, "static": o.is_static == 1,
                   "position_m": o.position_m.map(mm), "faces": faces_of(map, k, stride)})
        })
        .collect();
    let a = &map.arena;
    let terrain = map.terrain().map(|t| {
        terrain_json(&SceneTerrain::downsampled(
            t.rows(),
            t.cols(),
            t.heights_m(),
            t.cell_position_m(0, 0),
            [t.cell_m()[0], t.cell_m()[1]],
            SceneTerrain::MAX_SIDE,
        ))
    });
    json!({
        "name": s.name, "number": s.number, "algorithm": s.swarm_algorithm_type,
        "time_max_s": s.time_max, "total_steps": total_steps,
        "arena": {"min_m": a.min_m.map(mm), "max_m": a.max_m.map(mm),
                  "walled_axes": a.walled_axes, "periodic_axes": a.periodic_axes},
        "obstacles": obstacles, "terrain": terrain,
        "metric_names": metric_names,
    })
}

/// The dynamic obstacles whose pose changed since `last` (indices and poses), updating `last`.
pub fn moved_obstacles(world: &World, last: &mut Vec<[f64; 6]>) -> Vec<Value> {
    let map = world.map();
    last.resize(map.obstacles.len(), [f64::NAN; 6]);
    let mut out = Vec::new();
    for (k, o) in map.obstacles.iter().enumerate() {
        if o.is_static == 1 || o.id == coflyers_sim::map::WALL_ID {
            continue;
        }
        let pose = [
            o.position_m[0],
            o.position_m[1],
            o.position_m[2],
            o.rotation_rad[0],
            o.rotation_rad[1],
            o.rotation_rad[2],
        ];
        if pose != last[k] {
            last[k] = pose;
            out.push(json!({"index": k, "position_m": o.position_m.map(mm), "faces": faces_of(map, k, 1)}));
        }
    }
    out
}

/// One frame: time, progress, positions (x, y, z per drone, flat) and new metric rows.
pub fn frame(
    world: &World,
    agents: &[AgentObservation],
    metric_rows: Vec<Value>,
    moved: Vec<Value>,
) -> Value {
    let pos: Vec<Value> = agents.iter().flat_map(|a| a.position_m.map(mm)).collect();
    json!({
        "t_s": world.time_s(), "step": world.steps_done(), "total_steps": world.total_steps(),
        "positions_m": pos, "metrics": metric_rows, "moved": moved,
    })
}

/// Metric rows `from..` of the world as `[t, v0, v1, …]`.
pub fn metric_rows(world: &World, from: usize) -> Vec<Value> {
    let m = world.metrics();
    (from..m.len())
        .map(|k| {
            let mut row = vec![json!(m.times_s[k])];
            row.extend(
                m.row(k)
                    .iter()
                    .map(|&v| if v.is_finite() { json!(v) } else { Value::Null }),
            );
            Value::Array(row)
        })
        .collect()
}
