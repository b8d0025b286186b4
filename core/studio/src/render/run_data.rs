//! What a render reads from a run directory: `trajectory.csv` (positions per frame) and
//! `scenario.toml` (rebuilt into the map: obstacles, arena, terrain).

use std::path::Path;

use coflyers_abi::{ArenaView, Face};
use coflyers_sim::map::{Map, WALL_ID};
use coflyers_sim::record::SceneTerrain;
use coflyers_sim::scenario::load_str;

use super::RenderError;

/// Most trajectory rows read (a bound on memory: 24 bytes each).
pub const MAX_ROWS: usize = 20_000_000;
/// Terrain cells a side kept for drawing.
const TERRAIN_SIDE: usize = 80;

/// A run, ready to draw.
#[derive(Clone, Debug, Default)]
pub struct RunData {
    pub name: String,
    pub n_agents: usize,
    pub times_s: Vec<f64>,
    /// Frame-major positions (`positions_m[frame * n_agents + agent]`).
    pub positions_m: Vec<[f64; 3]>,
    pub arena: ArenaView,
    /// Obstacle faces (not the range walls), at their initial poses.
    pub faces: Vec<Face>,
    pub terrain: Option<SceneTerrain>,
}

impl RunData {
    /// Positions of frame `m`.
    pub fn frame(&self, m: usize) -> &[[f64; 3]] {
        &self.positions_m[m * self.n_agents..(m + 1) * self.n_agents]
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// True without frames.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }
}

/// Reads `dir/trajectory.csv` and, when present, `dir/scenario.toml`.
pub fn read(dir: &Path) -> Result<RunData, RenderError> {
    let mut data = read_trajectory(&dir.join(coflyers_lab::trajectory_csv::FILE_NAME))?;
    let scenario = dir.join("scenario.toml");
    if scenario.is_file() {
        read_scene(&scenario, &mut data)?;
    }
    Ok(data)
}

fn bad(path: &Path, message: impl Into<String>) -> RenderError {
    RenderError::Read {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_trajectory(path: &Path) -> Result<RunData, RenderError> {
    let mut csv = csv::Reader::from_path(path).map_err(|e| bad(path, e.to_string()))?;
    let headers = csv.headers().map_err(|e| bad(path, e.to_string()))?.clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(path, format!("no `{name}` column")))
    };
    let (cf, ct, cx, cy, cz) = (
        col("frame")?,
        col("t_s")?,
        col("x_m")?,
        col("y_m")?,
        col("z_m")?,
    );
    let mut data = RunData::default();
    let mut current: Option<u64> = None;
    let mut in_frame = 0usize;
    for (k, rec) in csv.records().enumerate() {
        let line = k + 2;
        if k >= MAX_ROWS {
            return Err(bad(path, format!("more than {MAX_ROWS} rows")));
        }
        let rec = rec.map_err(|e| bad(path, format!("line {line}: {e}")))?;
        let num = |c: usize| -> Result<f64, RenderError> {
            rec.get(c)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| {
                    bad(
                        path,
                        format!(
                            "line {line}, column {}: not a number",
                            headers.get(c).unwrap_or("?")
                        ),
                    )
                })
        };
        let frame = num(cf)? as u64;
        if current != Some(frame) {
            if current.is_some() {
                close_frame(&mut data, in_frame, path, line)?;
            }
            current = Some(frame);
            in_frame = 0;
            data.times_s.push(num(ct)?);
        }
        data.positions_m.push([num(cx)?, num(cy)?, num(cz)?]);
        in_frame += 1;
    }
    if current.is_some() {
        close_frame(&mut data, in_frame, path, 0)?;
    }
    if data.is_empty() {
        return Err(RenderError::Empty(path.to_path_buf()));
    }
    Ok(data)
}

/// The first frame fixes the number of agents; every later one must match it.
fn close_frame(
    data: &mut RunData,
    in_frame: usize,
    path: &Path,
    line: usize,
) -> Result<(), RenderError> {
    if data.times_s.len() == 1 {
        data.n_agents = in_frame;
    } else if in_frame != data.n_agents {
        return Err(bad(
            path,
            format!(
                "frame {} (ending before line {line}) has {in_frame} rows, the first had {}",
                data.times_s.len() - 1,
                data.n_agents
            ),
        ));
    }
    Ok(())
}

fn read_scene(path: &Path, data: &mut RunData) -> Result<(), RenderError> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
    let scenario = load_str(&text, Some(path), &[])
        .map_err(|e| bad(path, crate::scenarios::error_chain(&e)))?;
    data.name = scenario.name.clone();
    let map = Map::from_params(&scenario.map)
        .map_err(|e| bad(path, crate::scenarios::error_chain(&e)))?;
    data.arena = map.arena;
    data.faces = map
        .obstacles
        .iter()
        .filter(|o| o.id != WALL_ID)
        .flat_map(|o| {
            let first = o.first_face as usize;
            map.faces[first..first + o.face_count as usize]
                .iter()
                .copied()
        })
        .collect();
    data.terrain = map.terrain().map(|t| {
        SceneTerrain::downsampled(
            t.rows(),
            t.cols(),
            t.heights_m(),
            t.cell_position_m(0, 0),
            [t.cell_m()[0], t.cell_m()[1]],
            TERRAIN_SIDE,
        )
    });
    Ok(())
}
