//! `coflyers bench`: the default scenario's cost against the original, and how it grows with N;
//! with `--maps`, the cost of the map queries instead (lidar scan and collision per agent on the
//! full-size canyon terrain and on a ≥ 20 000-face mesh, face index against a brute-force scan
//! over all faces) and of shortened terrain and obstacle runs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use coflyers_sim::scenario::{Override, load_file};
use serde_json::json;

use crate::cpu_time::thread_cpu_s;
use crate::registry::Choice;
use crate::sim::build_world;

/// The original under GNU Octave: 929.07 CPU s for the default scenario (reference metadata);
/// the speed-up is reported for `configs/vasarhelyi.toml` only.
const ORIGINAL_CPU_S: f64 = 929.07;

/// The original under GNU Octave per shipped scenario, CPU s: Vasarhelyi from the reference
/// metadata of the default run, Vicsek from `vicsek95_h_d_l_n_meta.csv` (22.756 s; the other two
/// Vicsek configs have the same agent and step counts), Couzin from issue 3 ("19–27 CPU s" for
/// the four configs, no per-config numbers: the lower end is used, so the ratio is the
/// conservative one). `None`: no Octave time on record (the ratio is not reported).
const ORIGINALS: &[(&str, Option<f64>)] = &[
    ("configs/vasarhelyi.toml", Some(ORIGINAL_CPU_S)),
    ("configs/vicsek95_h_d_l_n.toml", Some(22.756)),
    ("configs/vicsek95_h_d_h_n.toml", Some(22.756)),
    ("configs/vicsek95_l_d_l_n.toml", Some(22.756)),
    ("configs/couzin2002_torus.toml", Some(19.0)),
    ("configs/couzin2002_swarm.toml", Some(19.0)),
    ("configs/couzin2002_dynamic_parallel.toml", Some(19.0)),
    (
        "configs/couzin2002_dynamic_highly_parallel.toml",
        Some(19.0),
    ),
    ("configs/pso.toml", None),
    ("configs/terrain.toml", None),
    ("configs/obstacles.toml", None),
];

/// The speed-up the issue asks for.
const TARGET_SPEEDUP: f64 = 1000.0;

/// Arguments of `coflyers bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Scenario to time (the default scenario of the original).
    #[arg(long, default_value = "configs/vasarhelyi.toml")]
    pub scenario: PathBuf,
    /// Swarm sizes for the scaling run (arena side grows with sqrt(N) to keep the density).
    #[arg(long, value_delimiter = ',', default_value = "64,256,1024,4096")]
    pub sizes: Vec<usize>,
    /// Simulated seconds per scaling run.
    #[arg(long, default_value_t = 20.0)]
    pub scaling_time_s: f64,
    /// Simulated seconds of the default-scenario run (default: the scenario's time_max).
    #[arg(long)]
    pub time_max: Option<f64>,
    /// Time only the scenario, without the scaling runs.
    #[arg(long)]
    pub no_scaling: bool,
    /// Also write the numbers as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Time the map queries (lidar, collision: face index vs brute force) and shortened runs of
    /// the terrain and obstacle scenarios instead of the default scenario and the scaling.
    #[arg(long)]
    pub maps: bool,
    /// Simulated seconds of the shortened terrain and obstacle runs (`--maps`).
    #[arg(long, default_value_t = 40.0)]
    pub maps_time_s: f64,
    /// Time every shipped scenario of the original in full (Vasarhelyi, the Vicsek and Couzin
    /// configs, PSO, terrain, obstacles) against the original's Octave CPU time.
    #[arg(long)]
    pub originals: bool,
    /// Runs per scenario with `--originals`; the fastest counts (the machine may be shared).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
}

struct Timed {
    cpu_s: f64,
    wall_s: f64,
    drone_steps: f64,
    agents: usize,
    fitness: f64,
    shills: usize,
}

fn time_run(args: &BenchArgs, overrides: &[Override]) -> Result<Timed> {
    time_scenario(&args.scenario, overrides)
}

fn time_scenario(path: &Path, overrides: &[Override]) -> Result<Timed> {
    let scenario = load_file(path, overrides)?;
    let plugin = Choice::resolve(&scenario.swarm_algorithm_type, None)?;
    let mut world = build_world(&scenario, &plugin)?;
    world.set_record_trajectory(false);
    let (w0, c0) = (Instant::now(), thread_cpu_s());
    world.run(&mut |_, _| {})?;
    let (wall_s, cpu_s) = (w0.elapsed().as_secs_f64(), thread_cpu_s() - c0);
    Ok(Timed {
        cpu_s,
        wall_s,
        drone_steps: world.steps_done() as f64 * scenario.number as f64,
        agents: scenario.number,
        fitness: world.averages().fitness,
        shills: world.shills().len(),
    })
}

fn set(s: String) -> Result<Override> {
    Ok(Override::parse(&s)?)
}

/// Runs the benchmark and prints a table.
pub fn run(args: BenchArgs) -> Result<()> {
    if args.maps {
        return maps::run(&args);
    }
    if args.originals {
        return originals(&args);
    }
    let mut base = Vec::new();
    if let Some(t) = args.time_max {
        base.push(set(format!("time_max={t}"))?);
    }
    let full = time_run(&args, &base)?;
    let ratio = ORIGINAL_CPU_S * (full.drone_steps / 10_265_600.0) / full.cpu_s;
    println!("scenario {}:", args.scenario.display());
    println!(
        "  {:.0} drone-steps in {:.3} CPU s ({:.3} s wall): {:.3e} drone-steps per CPU s, F = {:.5}",
        full.drone_steps,
        full.cpu_s,
        full.wall_s,
        full.drone_steps / full.cpu_s,
        full.fitness
    );
    if args.scenario.ends_with("vasarhelyi.toml") {
        println!(
            "  original under Octave: {ORIGINAL_CPU_S} CPU s for 10 265 600 drone-steps (same rate) -> {ratio:.0}x faster"
        );
    }
    let mut rows = Vec::new();
    println!(
        "scaling ({} s simulated each, arena side 30 m * sqrt(N/64)):",
        args.scaling_time_s
    );
    println!(
        "  {:>6} {:>10} {:>12} {:>14} {:>10}",
        "N", "CPU s", "ns/drone-step", "vs N=first", "shills"
    );
    let mut first = None;
    let sizes: &[usize] = if args.no_scaling { &[] } else { &args.sizes };
    for &n in sizes {
        let half = 15.0 * (n as f64 / 64.0).sqrt();
        let ov = vec![
            set(format!("number={n}"))?,
            set(format!("time_max={}", args.scaling_time_s))?,
            set(format!("map.x_range=[{}, {}]", -half, half))?,
            set(format!("map.y_range=[{}, {}]", -half, half))?,
        ];
        let t = time_run(&args, &ov)?;
        let ns = t.cpu_s / t.drone_steps * 1e9;
        let rel = ns / *first.get_or_insert(ns);
        println!(
            "  {n:>6} {:>10.3} {ns:>12.1} {rel:>13.2}x {:>10}",
            t.cpu_s, t.shills
        );
        rows.push(json!({"n": n, "shills": t.shills, "cpu_s": t.cpu_s, "wall_s": t.wall_s, "ns_per_drone_step": ns, "relative": rel}));
    }
    if let Some(path) = &args.json {
        let doc = json!({
            "default": {"cpu_s": full.cpu_s, "wall_s": full.wall_s, "drone_steps": full.drone_steps,
                         "fitness": full.fitness, "speedup_vs_octave": ratio},
            "scaling": rows,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(())
}

/// The `--originals` table: fastest of `repeat` full runs per scenario, ratio to Octave.
fn originals(args: &BenchArgs) -> Result<()> {
    println!(
        "{:<48} {:>7} {:>7} {:>10} {:>9} {:>10} {:>9}",
        "scenario (full run, fastest of repeats)",
        "agents",
        "steps",
        "CPU s",
        "ns/a-step",
        "Octave s",
        "speed-up"
    );
    let mut rows = Vec::new();
    let mut short = Vec::new();
    for &(path, octave_s) in ORIGINALS {
        let mut best: Option<Timed> = None;
        for _ in 0..args.repeat.max(1) {
            let t = time_scenario(Path::new(path), &[])?;
            if best.as_ref().is_none_or(|b| t.cpu_s < b.cpu_s) {
                best = Some(t);
            }
        }
        let Some(t) = best else { continue };
        let agents = t.agents;
        let steps = t.drone_steps / agents as f64;
        let ns = t.cpu_s / t.drone_steps * 1e9;
        let ratio = octave_s.map(|o| o / t.cpu_s);
        println!(
            "{path:<48} {agents:>7} {steps:>7.0} {:>10.4} {ns:>9.1} {:>10} {:>9}",
            t.cpu_s,
            octave_s.map_or("-".into(), |o| format!("{o:.3}")),
            ratio.map_or("-".into(), |r| format!("{r:.0}x")),
        );
        if ratio.is_some_and(|r| r < TARGET_SPEEDUP) {
            short.push(path);
        }
        rows.push(
            json!({"scenario": path, "agents": agents, "steps": steps, "cpu_s": t.cpu_s,
                         "wall_s": t.wall_s, "ns_per_agent_step": ns, "octave_cpu_s": octave_s,
                         "speedup_vs_octave": ratio, "fitness": t.fitness}),
        );
    }
    if short.is_empty() {
        println!("every scenario with an Octave time is at least {TARGET_SPEEDUP:.0}x faster");
    } else {
        println!(
            "below {TARGET_SPEEDUP:.0}x the Octave time: {}",
            short.join(", ")
        );
    }
    if let Some(path) = &args.json {
        std::fs::write(
            path,
            serde_json::to_string_pretty(&json!({"originals": rows}))?,
        )?;
    }
    Ok(())
}

mod maps {
    //! The `--maps` section.

    use std::f64::consts::{PI, TAU};
    use std::io::Write;
    use std::path::{Path, PathBuf};
    use std::time::Instant;

    use anyhow::{Context, Result};
    use coflyers_sim::map::Map;
    use coflyers_sim::map::geometry::point_triangle_distance;
    use coflyers_sim::math::{V3, cross, dot, sub};
    use coflyers_sim::scenario::{
        MapParams, ModelParams, SensorParams, ShillParams, TerrainParams, load_file,
    };
    use coflyers_sim::sensor::{Lidar, terrain_scan};
    use serde_json::{Value, json};

    use super::{BenchArgs, set, time_scenario};

    /// The original canyon image, used instead of the built-in canyon when present.
    const CANYON_PNG: &str = "tests/data/coflyers/terrain/canyon_snow_sub.png";

    /// Agents per query set.
    const AGENTS: usize = 64;

    /// A small deterministic generator (SplitMix64) for agent positions.
    struct Mix(u64);

    impl Mix {
        fn next_f64(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Triangles of a UV sphere of `radius_m` with `meridians` × `bands` (2·m·(b − 1) faces).
    pub(super) fn uv_sphere(meridians: usize, bands: usize, radius_m: f64) -> Vec<[V3; 3]> {
        let p = |m: usize, b: usize| {
            let theta = PI * b as f64 / bands as f64;
            let phi = TAU * m as f64 / meridians as f64;
            [
                radius_m * theta.sin() * phi.cos(),
                radius_m * theta.sin() * phi.sin(),
                radius_m * theta.cos(),
            ]
        };
        let mut t = Vec::with_capacity(2 * meridians * bands);
        for b in 0..bands {
            for m in 0..meridians {
                let (a, c) = (p(m, b), p(m + 1, b + 1));
                if b + 1 < bands {
                    t.push([a, p(m, b + 1), c]);
                }
                if b > 0 {
                    t.push([a, c, p(m + 1, b)]);
                }
            }
        }
        t
    }

    /// Writes `tris` as a binary STL file.
    pub(super) fn write_stl(path: &Path, tris: &[[V3; 3]]) -> Result<()> {
        let mut bytes = Vec::with_capacity(84 + 50 * tris.len());
        bytes.extend_from_slice(&[0u8; 80]);
        let n = u32::try_from(tris.len()).context("too many triangles for an STL file")?;
        bytes.extend_from_slice(&n.to_le_bytes());
        for t in tris {
            for x in [0.0f32; 3] {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
            for v in t {
                for &x in v {
                    bytes.extend_from_slice(&(x as f32).to_le_bytes());
                }
            }
            bytes.extend_from_slice(&[0u8; 2]);
        }
        let mut f =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        f.write_all(&bytes)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }

    /// A map holding only the STL at `path` (no walls, no shills).
    pub(super) fn mesh_map(path: &Path) -> Result<Map> {
        Ok(Map::from_params(&MapParams {
            activate: true,
            x_range: None,
            y_range: None,
            z_range: None,
            shill: ShillParams {
                activate: false,
                ..ShillParams::default()
            },
            model: vec![ModelParams::new(path, [0.0; 3])],
            ..MapParams::default()
        })?)
    }

    /// The §5.2 beam–triangle rule (Cramer), for the brute-force reference.
    fn hit(a: V3, b: V3, c: V3, p: V3, d: V3, r_min: f64, r_max: f64) -> Option<f64> {
        let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(a, p));
        let n = cross(ab, ac);
        let nd = dot(n, d);
        if nd == 0.0 {
            return None;
        }
        let u = dot(cross(ap, ac), d) / -nd;
        let v = dot(cross(ab, ap), d) / -nd;
        let t = dot(n, ap) / nd;
        let ok = v >= 0.0
            && u + v <= 1.0
            && (0.0..=1.0).contains(&u)
            && t >= 0.0
            && t >= r_min
            && t <= r_max;
        ok.then_some(t)
    }

    /// Brute force over all faces: the faces at exact distance < r_max, each tested against
    /// every beam (agents unrotated, beam directions of `lidar`'s grid), then the terrain scan as
    /// in the world's lidar (`terrain_row` holds one elevation row).
    pub(super) fn brute_scan(
        map: &Map,
        lidar: &Lidar,
        p: V3,
        s: &SensorParams,
        terrain_row: &mut [f64],
        out: &mut [f64],
    ) {
        out.fill(f64::INFINITY);
        let dirs = lidar.grid().directions();
        for f in &map.faces {
            if point_triangle_distance(p, f.a_m, f.b_m, f.c_m) >= s.r_sense_max_m {
                continue;
            }
            for (r, &d) in out.iter_mut().zip(dirs) {
                if let Some(t) = hit(f.a_m, f.b_m, f.c_m, p, d, s.r_sense_min_m, s.r_sense_max_m) {
                    *r = r.min(t);
                }
            }
        }
        if let Some(t) = map.terrain() {
            let az = lidar.grid().azimuth_rad();
            terrain_scan(t, p, 0.0, az, s.r_sense_min_m, s.r_sense_max_m, terrain_row);
            for row in out.chunks_exact_mut(az.len()) {
                for (r, &t) in row.iter_mut().zip(terrain_row.iter()) {
                    *r = r.min(t);
                }
            }
        }
    }

    /// Brute-force collision: some face at exact distance < r_m.
    pub(super) fn brute_collides(map: &Map, p: V3, r_m: f64) -> bool {
        map.faces
            .iter()
            .any(|f| point_triangle_distance(p, f.a_m, f.b_m, f.c_m) < r_m)
    }

    /// Per-agent costs (ns) of one query set, and how far the index and brute force disagree.
    pub(super) struct Costs {
        pub faces: usize,
        pub lidar_index_ns: f64,
        pub lidar_brute_ns: f64,
        pub collide_index_ns: f64,
        pub collide_brute_ns: f64,
        pub max_range_diff_m: f64,
        pub collision_mismatches: usize,
        pub collisions: usize,
    }

    /// Mean ns per call of `f` over `agents`, repeated until ≥ 0.2 s or `max_reps`.
    fn per_agent_ns(agents: &[V3], max_reps: usize, mut f: impl FnMut(usize, V3)) -> f64 {
        let t0 = Instant::now();
        let mut calls = 0usize;
        for _ in 0..max_reps.max(1) {
            for (i, &p) in agents.iter().enumerate() {
                f(i, p);
            }
            calls += agents.len();
            if t0.elapsed().as_secs_f64() > 0.2 {
                break;
            }
        }
        t0.elapsed().as_secs_f64() * 1e9 / calls.max(1) as f64
    }

    /// Times lidar scans and collision queries at `agents` in `map`, index against brute force.
    pub(super) fn measure(
        map: &Map,
        s: &SensorParams,
        agents: &[V3],
        r_coll_m: f64,
        max_reps: usize,
    ) -> Costs {
        let mut lidar = Lidar::new(s, agents.len(), map);
        let mut brute = vec![f64::INFINITY; agents.len() * lidar.grid().n_beams()];
        let mut row = vec![f64::INFINITY; lidar.grid().n_azimuth()];
        let n = lidar.grid().n_beams();
        let lidar_index_ns = per_agent_ns(agents, max_reps, |i, p| {
            lidar.scan_agent(i, p, [0.0; 3], map);
        });
        let lidar_brute_ns = per_agent_ns(agents, max_reps, |i, p| {
            brute_scan(map, &lidar, p, s, &mut row, &mut brute[i * n..(i + 1) * n]);
        });
        let mut max_range_diff_m: f64 = 0.0;
        for (a, b) in lidar.ranges_m().iter().zip(&brute) {
            let d = if a == b { 0.0 } else { (a - b).abs() };
            max_range_diff_m = max_range_diff_m.max(d);
        }
        let mut hits = vec![false; agents.len()];
        let collide_index_ns = per_agent_ns(agents, max_reps * 20, |i, p| {
            hits[i] = std::hint::black_box(map.collides(p, r_coll_m));
        });
        let mut brute_hits = vec![false; agents.len()];
        let collide_brute_ns = per_agent_ns(agents, max_reps * 20, |i, p| {
            brute_hits[i] = std::hint::black_box(brute_collides(map, p, r_coll_m));
        });
        Costs {
            faces: map.faces.len(),
            lidar_index_ns,
            lidar_brute_ns,
            collide_index_ns,
            collide_brute_ns,
            max_range_diff_m,
            collision_mismatches: hits.iter().zip(&brute_hits).filter(|(a, b)| a != b).count(),
            collisions: hits.iter().filter(|&&h| h).count(),
        }
    }

    fn report(label: &str, c: &Costs) -> Value {
        println!("  {label}: {} faces", c.faces);
        println!(
            "    lidar scan    {:>12.0} ns/agent (face index) {:>12.0} ns/agent (brute force) {:>8.1}x",
            c.lidar_index_ns,
            c.lidar_brute_ns,
            c.lidar_brute_ns / c.lidar_index_ns
        );
        println!(
            "    collision     {:>12.0} ns/agent (face index) {:>12.0} ns/agent (brute force) {:>8.1}x",
            c.collide_index_ns,
            c.collide_brute_ns,
            c.collide_brute_ns / c.collide_index_ns
        );
        println!(
            "    agreement: max range difference {:.2e} m, collision mismatches {} ({} of {AGENTS} agents collide)",
            c.max_range_diff_m, c.collision_mismatches, c.collisions
        );
        json!({
            "faces": c.faces,
            "lidar_index_ns_per_agent": c.lidar_index_ns,
            "lidar_brute_ns_per_agent": c.lidar_brute_ns,
            "lidar_ratio": c.lidar_brute_ns / c.lidar_index_ns,
            "collision_index_ns_per_agent": c.collide_index_ns,
            "collision_brute_ns_per_agent": c.collide_brute_ns,
            "collision_ratio": c.collide_brute_ns / c.collide_index_ns,
            "max_range_difference_m": c.max_range_diff_m,
            "collision_mismatches": c.collision_mismatches,
        })
    }

    /// Agents scattered 0 … 3 m off a sphere of `radius_m` (inside and outside).
    pub(super) fn agents_near_sphere(radius_m: f64, n: usize, seed: u64) -> Vec<V3> {
        let mut g = Mix(seed);
        (0..n)
            .map(|_| {
                let z: f64 = 2.0 * g.next_f64() - 1.0;
                let phi = TAU * g.next_f64();
                let r = radius_m + 6.0 * g.next_f64() - 3.0;
                let s = (1.0 - z * z).sqrt();
                [r * s * phi.cos(), r * s * phi.sin(), r * z]
            })
            .collect()
    }

    /// Runs the `--maps` section and prints its tables.
    pub fn run(args: &BenchArgs) -> Result<()> {
        let mut doc = serde_json::Map::new();
        println!(
            "map queries per agent ({AGENTS} agents, lidar {} beams):",
            {
                let p = SensorParams::default();
                coflyers_sim::sensor::beam_counts(&p).0
            }
        );

        // (a) The canyon terrain at full size, with the scenario's range walls.
        let terrain_path = Path::new("configs/terrain.toml");
        let mut scenario = load_file(terrain_path, &[])?;
        let png = PathBuf::from(CANYON_PNG);
        let source = if png.is_file() {
            if let Some(t) = scenario.map.terrain.as_mut() {
                *t = TerrainParams {
                    png: Some(png.clone()),
                    builtin: None,
                    rows: None,
                    cols: None,
                    ..t.clone()
                };
            }
            format!("original image {}", png.display())
        } else {
            "built-in canyon".to_string()
        };
        let map = Map::from_params(&scenario.map)?;
        let (rows, cols) = map
            .terrain()
            .map(|t| (t.rows(), t.cols()))
            .unwrap_or_default();
        let [xr, yr] = [
            scenario.map.x_range.unwrap_or([-100.0, 100.0]),
            scenario.map.y_range.unwrap_or([-100.0, 100.0]),
        ];
        // Agents 2 m above the ground at random places: the canyon's walls around them are
        // higher, so the terrain scan has obstacles to find.
        let mut g = Mix(1);
        let agents: Vec<V3> = (0..AGENTS)
            .map(|_| {
                let (x, y) = (
                    xr[0] + (xr[1] - xr[0]) * g.next_f64(),
                    yr[0] + (yr[1] - yr[0]) * g.next_f64(),
                );
                let ground = map
                    .terrain()
                    .and_then(|t| t.height_at_m(x, y))
                    .unwrap_or(0.0);
                [x, y, ground + 2.0]
            })
            .collect();
        let mut terrain_rows = Vec::new();
        for r_max in [3.0, 20.0] {
            let s = SensorParams {
                activate: true,
                r_sense_max_m: r_max,
                ..SensorParams::default()
            };
            let label = format!(
                "canyon {cols}×{rows} ({source}) + range walls, agents 2 m above ground, r_sense_max = {r_max} m (lidar = faces + terrain scan)"
            );
            let c = measure(&map, &s, &agents, 0.4, 200);
            let mut v = report(&label, &c);
            if let Some(t) = map.terrain() {
                let ns = per_agent_ns(&agents, 4000, |_, p| {
                    std::hint::black_box(t.is_below(p));
                });
                println!("    terrain below-test {ns:>8.1} ns/agent");
                v["terrain_below_ns_per_agent"] = json!(ns);
            }
            v["r_sense_max_m"] = json!(r_max);
            terrain_rows.push(v);
        }
        doc.insert(
            "canyon".into(),
            json!({"rows": rows, "cols": cols, "source": source, "runs": terrain_rows}),
        );

        // (b) A finely tessellated sphere (radius 10 m, 128 × 80: 20 224 faces) from an STL file.
        let tris = uv_sphere(128, 80, 10.0);
        let stl =
            std::env::temp_dir().join(format!("coflyers-bench-sphere-{}.stl", std::process::id()));
        write_stl(&stl, &tris)?;
        let mesh = mesh_map(&stl);
        let _ = std::fs::remove_file(&stl);
        let mesh = mesh?;
        let agents = agents_near_sphere(10.0, AGENTS, 2);
        let s = SensorParams {
            activate: true,
            ..SensorParams::default()
        };
        let c = measure(&mesh, &s, &agents, 0.4, 20);
        let v = report(
            "sphere mesh r = 10 m, agents within 3 m of it, r_sense_max = 3 m",
            &c,
        );
        doc.insert("mesh".into(), v);

        // Shortened runs of the terrain and obstacle scenarios.
        println!("shortened runs ({} s simulated):", args.maps_time_s);
        let mut runs = Vec::new();
        for path in ["configs/terrain.toml", "configs/obstacles.toml"] {
            let ov = vec![set(format!("time_max={}", args.maps_time_s))?];
            let t = time_scenario(Path::new(path), &ov)?;
            println!(
                "  {path}: {:.0} drone-steps in {:.3} CPU s ({:.3} s wall): {:.0} ns/drone-step, F = {:.5}",
                t.drone_steps,
                t.cpu_s,
                t.wall_s,
                t.cpu_s / t.drone_steps * 1e9,
                t.fitness
            );
            runs.push(json!({"scenario": path, "time_max_s": args.maps_time_s, "cpu_s": t.cpu_s,
                             "wall_s": t.wall_s, "drone_steps": t.drone_steps, "fitness": t.fitness}));
        }
        doc.insert("runs".into(), json!(runs));
        if let Some(path) = &args.json {
            std::fs::write(path, serde_json::to_string_pretty(&Value::Object(doc))?)?;
        }
        Ok(())
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn the_face_index_and_brute_force_agree_on_a_generated_mesh() {
            let tris = uv_sphere(40, 30, 5.0);
            assert_eq!(tris.len(), 2 * 40 * 29);
            let dir = tempfile::tempdir().unwrap();
            let stl = dir.path().join("sphere.stl");
            write_stl(&stl, &tris).unwrap();
            let map = mesh_map(&stl).unwrap();
            assert_eq!(map.faces.len(), tris.len());
            let agents = agents_near_sphere(5.0, 16, 7);
            let s = SensorParams {
                activate: true,
                ..SensorParams::default()
            };
            let c = measure(&map, &s, &agents, 0.4, 1);
            assert!(c.max_range_diff_m < 1e-9, "{}", c.max_range_diff_m);
            assert_eq!(c.collision_mismatches, 0);
            // Agents 0 … 3 m off the surface: most see it (the comparison is not all misses).
            let mut lidar = Lidar::new(&s, agents.len(), &map);
            let mut seeing = 0;
            for (i, &p) in agents.iter().enumerate() {
                lidar.scan_agent(i, p, [0.0; 3], &map);
                seeing += usize::from(lidar.agent_ranges_m(i).iter().any(|r| r.is_finite()));
            }
            assert!(seeing >= agents.len() / 2, "{seeing} of {}", agents.len());
        }

        #[test]
        fn the_written_stl_keeps_the_sphere() {
            let tris = uv_sphere(16, 8, 2.0);
            let dir = tempfile::tempdir().unwrap();
            let stl = dir.path().join("s.stl");
            write_stl(&stl, &tris).unwrap();
            let map = mesh_map(&stl).unwrap();
            // Every vertex on the radius-2 sphere (f32 precision), and an outward normal.
            for f in &map.faces {
                for v in [f.a_m, f.b_m, f.c_m] {
                    assert!((dot(v, v).sqrt() - 2.0).abs() < 1e-6);
                }
                assert!(dot(f.normal, f.a_m) > 0.0);
            }
            assert!(map.collides([0.0, 0.0, 2.1], 0.2));
            assert!(!map.collides([0.0, 0.0, 2.5], 0.2));
            assert!(brute_collides(&map, [0.0, 0.0, 2.1], 0.2));
        }
    }
}
