//! The motion models against the original: the first 200 quadcopter steps of the default
//! scenario (`tests/data/reference/vasarhelyi_default_trace_*.csv`) and hand-computed single
//! steps of the two point models.

use std::path::PathBuf;

use coflyers_abi::{AgentObservation, ControlMode, UpperCommand};
use coflyers_sim::motion::MotionSwarm;
use coflyers_sim::motion::params::{
    MotionModelKind, MotionParams, PointMassParams, PointMassRotationParams,
};

const DT_S: f64 = 0.0025;
const N_DRONES: usize = 64;
const N_STEPS: usize = 200;

fn reference(name: &str) -> PathBuf {
    coflyers_tests::data("reference").join(name)
}

/// A numeric CSV: header names and rows.
struct Table {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn read(name: &str) -> Self {
        let path = reference(name);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let mut lines = text.lines();
        let names = lines
            .next()
            .expect("header")
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|v| v.trim().parse().expect("number"))
                    .collect()
            })
            .collect();
        Self { names, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    }

    /// The values of consecutive columns `first..first+n` of every row.
    fn block(&self, first: &str, n: usize) -> Vec<Vec<f64>> {
        let c = self.col(first);
        self.rows.iter().map(|r| r[c..c + n].to_vec()).collect()
    }
}

/// Per-step, per-drone rows of a trace file (checks the step and id columns).
fn by_step(t: &Table, first: &str, n: usize) -> Vec<Vec<Vec<f64>>> {
    assert_eq!(t.rows.len(), N_STEPS * N_DRONES);
    let (cs, ci) = (t.col("step"), t.col("id"));
    let vals = t.block(first, n);
    let mut out = vec![vec![Vec::new(); N_DRONES]; N_STEPS];
    for (r, v) in t.rows.iter().zip(vals) {
        let (s, i) = (r[cs] as usize, r[ci] as usize);
        out[s - 1][i - 1] = v;
    }
    out
}

/// Worst relative error |a − b| / max(|b|, floor) seen so far, and where.
#[derive(Default)]
struct Worst {
    rel: f64,
    at: String,
}

impl Worst {
    fn check(&mut self, a: f64, b: f64, floor: f64, what: impl FnOnce() -> String) {
        let rel = (a - b).abs() / b.abs().max(floor);
        if rel.is_nan() || rel > self.rel {
            self.rel = if rel.is_nan() { f64::INFINITY } else { rel };
            self.at = format!("{} (ours {a:e}, reference {b:e})", what());
        }
    }
}

const TOL: f64 = 1e-9;
/// Absolute floor of the relative error's denominator.
const FLOOR: f64 = 1e-6;

const STATE_NAMES: [&str; 17] = [
    "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r", "w1", "w2", "w3", "w4",
];

// Steps, drones and rows index several parallel tables: plain indices read best.
#[allow(clippy::needless_range_loop)]
#[test]
fn quadcopter_matches_the_first_200_steps_of_the_original() {
    let init = Table::read("vasarhelyi_default_initial_states.csv");
    let states = by_step(&Table::read("vasarhelyi_default_trace_states.csv"), "x", 17);
    let cmds = Table::read("vasarhelyi_default_trace_commands.csv");
    let upper = by_step(&cmds, "cu1", 12);
    let bottom = by_step(&cmds, "cb1", 4);

    assert_eq!(init.rows.len(), N_DRONES);
    let (cx, cv) = (init.col("x"), init.col("vx"));
    let pos: Vec<[f64; 3]> = init
        .rows
        .iter()
        .map(|r| [r[cx], r[cx + 1], r[cx + 2]])
        .collect();
    let vel: Vec<[f64; 3]> = init
        .rows
        .iter()
        .map(|r| [r[cv], r[cv + 1], r[cv + 2]])
        .collect();

    let mut swarm = MotionSwarm::new(
        MotionModelKind::Quadcopter,
        &MotionParams::default(),
        &pos,
        &vel,
    );
    assert_eq!(swarm.n_agents(), N_DRONES);
    let mut commands = vec![UpperCommand::default(); N_DRONES];
    let mut obs = vec![AgentObservation::default(); N_DRONES];
    let set_commands = |commands: &mut [UpperCommand], s: usize| {
        for (c, rows) in commands.iter_mut().zip(&upper[s]) {
            let r: [f64; 12] = rows.as_slice().try_into().unwrap();
            *c = UpperCommand::from_rows(ControlMode::VELOCITY_HORIZONTAL, &r);
        }
    };

    // t = 0: the reset call on the initial state with the first upper command.
    set_commands(&mut commands, 0);
    swarm.bottom_control(true, &commands, DT_S);

    let (mut worst_cb, mut worst_state, mut worst_obs) =
        (Worst::default(), Worst::default(), Worst::default());
    let mut row = [0.0; 17];
    let mut prev_v: Vec<[f64; 3]> = vel.clone();
    for s in 0..N_STEPS {
        set_commands(&mut commands, s);
        swarm.bottom_control(false, &commands, DT_S);
        for i in 0..N_DRONES {
            let cb = swarm.bottom_rows(i);
            for k in 0..4 {
                worst_cb.check(cb[k], bottom[s][i][k], FLOOR, || {
                    format!("step {} drone {} cb{}", s + 1, i + 1, k + 1)
                });
            }
        }
        swarm.step(DT_S);
        swarm.observe(&mut obs);
        for i in 0..N_DRONES {
            assert_eq!(swarm.state_rows(i, &mut row), 17);
            let reference = &states[s][i];
            for k in 0..17 {
                worst_state.check(row[k], reference[k], FLOOR, || {
                    format!("step {} drone {} {}", s + 1, i + 1, STATE_NAMES[k])
                });
            }
            // The observation: position, velocity, acceleration = Δv/dt of the trace, attitude.
            let o = &obs[i];
            let v = [reference[3], reference[4], reference[5]];
            for k in 0..3 {
                let at = |what: &str| format!("step {} drone {} {what} {k}", s + 1, i + 1);
                worst_obs.check(o.position_m[k], reference[k], FLOOR, || at("position"));
                worst_obs.check(o.velocity_mps[k], v[k], FLOOR, || at("velocity"));
                let a_ref = (v[k] - prev_v[i][k]) / DT_S;
                // Δv/dt loses digits to cancellation: compare to 1e-6 of gravity.
                assert!(
                    (o.acceleration_mps2[k] - a_ref).abs() <= 1e-5,
                    "step {} drone {} acc {k}: {} vs {a_ref}",
                    s + 1,
                    i + 1,
                    o.acceleration_mps2[k]
                );
            }
            prev_v[i] = v;
            let att = zxy_reference([reference[6], reference[7], reference[8], reference[9]]);
            for k in 0..3 {
                worst_obs.check(o.attitude_rad[k], att[k], FLOOR, || {
                    format!("step {} drone {} attitude {k}", s + 1, i + 1)
                });
            }
        }
    }
    eprintln!(
        "worst bottom-command relative error: {:e} at {}",
        worst_cb.rel, worst_cb.at
    );
    eprintln!(
        "worst state relative error: {:e} at {}",
        worst_state.rel, worst_state.at
    );
    eprintln!(
        "worst observation relative error: {:e} at {}",
        worst_obs.rel, worst_obs.at
    );
    assert!(
        worst_cb.rel <= TOL,
        "bottom command: {:e} at {}",
        worst_cb.rel,
        worst_cb.at
    );
    assert!(
        worst_state.rel <= TOL,
        "state: {:e} at {}",
        worst_state.rel,
        worst_state.at
    );
    assert!(
        worst_obs.rel <= TOL,
        "observation: {:e} at {}",
        worst_obs.rel,
        worst_obs.at
    );
}

/// ZXY Euler angles [yaw, roll, pitch] of the normalised quaternion by the spec's formulas with
/// libm (an independent check of the model's own conversion).
fn zxy_reference(q: [f64; 4]) -> [f64; 3] {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    [
        (2.0 * (w * z - x * y)).atan2(1.0 - 2.0 * (x * x + z * z)),
        (2.0 * (w * x + y * z)).asin(),
        (2.0 * (w * y - x * z)).atan2(1.0 - 2.0 * (x * x + y * y)),
    ]
}

// ---------------------------------------------------------------------------------------------
// Point models: hand-computed single steps.

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-14 * y.abs().max(1.0))
}

fn cmd(mode: ControlMode, pos: [f64; 3], vel: [f64; 3], acc: [f64; 3]) -> UpperCommand {
    UpperCommand {
        mode,
        position_m: pos,
        velocity_mps: vel,
        acceleration_mps2: acc,
        ..UpperCommand::default()
    }
}

/// One agent: bottom_control + step; returns (bottom rows, state rows, observation).
fn one_step(
    kind: MotionModelKind,
    params: &MotionParams,
    x: [f64; 3],
    v: [f64; 3],
    c: UpperCommand,
    period_s: f64,
    dt_s: f64,
) -> ([f64; 4], [f64; 6], AgentObservation) {
    let mut m = MotionSwarm::new(kind, params, &[x], &[v]);
    m.bottom_control(true, &[c], period_s);
    m.step(dt_s);
    let mut rows = [0.0; 6];
    assert_eq!(m.state_rows(0, &mut rows), 6);
    let mut obs = [AgentObservation {
        id: 7,
        flags: 3,
        ..Default::default()
    }];
    m.observe(&mut obs);
    assert_eq!(
        (obs[0].id, obs[0].flags),
        (7, 3),
        "observe must not touch id/flags"
    );
    (m.bottom_rows(0), rows, obs[0])
}

#[test]
fn point_mass_single_steps() {
    let pm = MotionKind::pm(PointMassParams::default());
    let z = [0.0; 3];

    // Mode 7: horizontal velocity ff (0.4, 0), height error 0.3 → v_d = (0.4, 0, 0.3) (the vz ff
    // 0.7 is masked out, bit 4 unset); a = (v_d − v)/T_v = (0.4, 0, 0.3); x moves with the old v.
    let c = cmd(
        ControlMode::VELOCITY_HORIZONTAL,
        [5.0, 5.0, 1.3],
        [0.4, 0.0, 0.7],
        z,
    );
    let (b, s, o) = pm.step([0.0, 0.0, 1.0], z, c, 0.1);
    assert!(close(&b, &[0.4, 0.0, 0.3, 0.0]), "{b:?}");
    assert!(close(&s, &[0.0, 0.0, 1.0, 0.04, 0.0, 0.03]), "{s:?}");
    assert!(close(&o.acceleration_mps2, &[0.4, 0.0, 0.3]) && o.attitude_rad == [0.0; 3]);

    // Same, moving at (0.1, 0.2, 0): x += v·dt; a = (0.3, −0.2, 0.3).
    let (b, s, _) = pm.step([0.0, 0.0, 1.0], [0.1, 0.2, 0.0], c, 0.1);
    assert!(close(&b, &[0.3, -0.2, 0.3, 0.0]), "{b:?}");
    assert!(close(&s, &[0.01, 0.02, 1.0, 0.13, 0.18, 0.03]), "{s:?}");

    // Caps, T_v = 0.25: target (30, 40, 0) → v_d = (30, 40, 0) capped to 1.5 = (0.9, 1.2, 0);
    // a = (3.6, 4.8, 0) capped to a_max 2 = (1.2, 1.6, 0); after dt = 1, v = (1.2, 1.6, 0) is
    // capped to (0.9, 1.2, 0).
    let pm_fast = MotionKind::pm(PointMassParams {
        t_v: 0.25,
        ..PointMassParams::default()
    });
    let c = cmd(ControlMode::POSITION, [30.0, 40.0, 0.0], [9.0; 3], [9.0; 3]);
    let (b, s, o) = pm_fast.step(z, z, c, 1.0);
    assert!(close(&b, &[3.6, 4.8, 0.0, 0.0]), "{b:?}");
    assert!(
        close(&o.acceleration_mps2, &[1.2, 1.6, 0.0]),
        "{:?}",
        o.acceleration_mps2
    );
    assert!(close(&s, &[0.0, 0.0, 0.0, 0.9, 1.2, 0.0]), "{s:?}");

    // Mode 6: 3-D velocity ff, no position loop: a = v_ff − v.
    let c = cmd(ControlMode::VELOCITY, [9.0; 3], [0.1, -0.2, 0.3], [9.0; 3]);
    let (b, _, _) = pm.step(z, [0.1, 0.0, 0.0], c, 0.1);
    assert!(close(&b, &[0.0, -0.2, 0.3, 0.0]), "{b:?}");

    // Mode 8: acceleration ff only.
    let c = cmd(
        ControlMode::ACCELERATION,
        [9.0; 3],
        [9.0; 3],
        [0.1, 0.2, -0.3],
    );
    let (b, s, _) = pm.step(z, [0.5, 0.0, 0.0], c, 0.5);
    assert!(close(&b, &[0.1, 0.2, -0.3, 0.0]), "{b:?}");
    assert!(close(&s, &[0.25, 0.0, 0.0, 0.55, 0.1, -0.15]), "{s:?}");
}

#[test]
fn point_mass_rotation_single_steps() {
    // speed_max 0.1, theta_max 0.7 rad/s, T_p 0.1; bottom period 0.1 → at most 0.07 rad/step.
    let pmr = MotionKind::pmr(PointMassRotationParams::default());
    let (z, dt) = ([0.0; 3], 0.1);
    let (s7, c7) = (0.07f64.sin(), 0.07f64.cos());
    let vel7 = |ff: [f64; 3]| cmd(ControlMode::VELOCITY_HORIZONTAL, [9.0, 9.0, 1.0], ff, z);

    // A quarter turn to the left is limited to +0.07 rad at the desired speed 0.1; the new
    // velocity moves the agent (semi-implicit).
    let (b, s, o) = pmr.step([0.0, 0.0, 1.0], [0.1, 0.0, 0.0], vel7([0.0, 0.1, 0.0]), dt);
    let v = [0.1 * c7, 0.1 * s7, 0.0];
    assert!(close(&b[..3], &v) && b[3] == 0.0, "{b:?}");
    assert!(
        close(&s, &[0.1 * v[0], 0.1 * v[1], 1.0, v[0], v[1], 0.0]),
        "{s:?}"
    );
    assert!(o.acceleration_mps2 == [0.0; 3] && close(&o.velocity_mps, &v));

    // To the right, at the desired speed 0.05.
    let (b, _, _) = pmr.step(
        [0.0, 0.0, 1.0],
        [0.1, 0.0, 0.0],
        vel7([0.0, -0.05, 0.0]),
        dt,
    );
    assert!(close(&b[..3], &[0.05 * c7, -0.05 * s7, 0.0]), "{b:?}");

    // A turn within the limit lands on the desired velocity.
    let ff = [0.08 * 0.03f64.cos(), 0.08 * 0.03f64.sin(), 0.0];
    let (b, _, _) = pmr.step([0.0, 0.0, 1.0], [0.1, 0.0, 0.0], vel7(ff), dt);
    assert!(close(&b[..3], &ff), "{b:?}");

    // Height error 0.005 → v_dz = 0.05; v_d = (0.1, 0, 0.05) capped to 0.1 (3-D).
    let k = 0.1 / (0.1f64 * 0.1 + 0.05 * 0.05).sqrt();
    let (b, _, _) = pmr.step(
        [0.0, 0.0, 0.995],
        [0.1, 0.0, 0.0],
        vel7([0.1, 0.0, 0.0]),
        dt,
    );
    assert!(close(&b[..3], &[0.1 * k, 0.0, 0.05 * k]), "{b:?}");

    // Mode 5: v_d = (x_d − x)/T_p = (0.05, 0, 0) (3-D), already in line with v.
    let c = cmd(ControlMode::POSITION, [0.005, 0.0, 1.0], z, z);
    let (b, _, _) = pmr.step([0.0, 0.0, 1.0], [0.02, 0.0, 0.0], c, dt);
    assert!(close(&b[..3], &[0.05, 0.0, 0.0]), "{b:?}");

    // Mode 6: 3-D turn from +x towards +z by 0.07 rad (Rodrigues about −y).
    let c = cmd(ControlMode::VELOCITY, [9.0; 3], [0.0, 0.0, 0.1], z);
    let (b, _, _) = pmr.step(z, [0.1, 0.0, 0.0], c, dt);
    assert!(close(&b[..3], &[0.1 * c7, 0.0, 0.1 * s7]), "{b:?}");

    // Bug #24 guards: zero speed takes the desired velocity, zero desired speed stops.
    let (b, _, _) = pmr.step([0.0, 0.0, 1.0], z, vel7([0.05, 0.0, 0.0]), dt);
    assert!(close(&b[..3], &[0.05, 0.0, 0.0]), "{b:?}");
    let (b, _, _) = pmr.step([0.0, 0.0, 1.0], [0.1, 0.0, 0.0], vel7(z), dt);
    assert!(close(&b[..3], &z), "{b:?}");
    let c = cmd(ControlMode::VELOCITY, [9.0; 3], [0.0, 0.1, 0.0], z);
    let (b, _, _) = pmr.step(z, z, c, dt);
    assert!(close(&b[..3], &[0.0, 0.1, 0.0]), "{b:?}");

    // Mode 8 is not in the pmr table: hold in place (stop), no panic.
    let c = cmd(ControlMode::ACCELERATION, [9.0; 3], [9.0; 3], [1.0; 3]);
    let (b, s, _) = pmr.step([1.0, 2.0, 3.0], [0.1, 0.0, 0.0], c, dt);
    assert!(
        close(&b[..3], &z) && close(&s, &[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]),
        "{b:?} {s:?}"
    );
}

/// A point model with its parameters, for one-step checks.
struct MotionKind {
    kind: MotionModelKind,
    params: MotionParams,
}

impl MotionKind {
    fn pm(p: PointMassParams) -> Self {
        Self {
            kind: MotionModelKind::PointMass,
            params: MotionParams {
                point_mass: p,
                ..MotionParams::default()
            },
        }
    }

    fn pmr(p: PointMassRotationParams) -> Self {
        Self {
            kind: MotionModelKind::PointMassRotation,
            params: MotionParams {
                point_mass_rotation: p,
                ..MotionParams::default()
            },
        }
    }

    /// bottom_control with period = dt, then one step of dt.
    fn step(
        &self,
        x: [f64; 3],
        v: [f64; 3],
        c: UpperCommand,
        dt_s: f64,
    ) -> ([f64; 4], [f64; 6], AgentObservation) {
        one_step(self.kind, &self.params, x, v, c, dt_s, dt_s)
    }
}

// ---------------------------------------------------------------------------------------------
// Speed (run with `cargo test --release -p coflyers-sim --test motion_reference -- --ignored`).

#[test]
#[ignore = "timing; run in release"]
fn quadcopter_default_scenario_speed() {
    let init = Table::read("vasarhelyi_default_initial_states.csv");
    let cmds = Table::read("vasarhelyi_default_trace_commands.csv");
    let upper = by_step(&cmds, "cu1", 12);
    let (cx, cv) = (init.col("x"), init.col("vx"));
    let pos: Vec<[f64; 3]> = init
        .rows
        .iter()
        .map(|r| [r[cx], r[cx + 1], r[cx + 2]])
        .collect();
    let vel: Vec<[f64; 3]> = init
        .rows
        .iter()
        .map(|r| [r[cv], r[cv + 1], r[cv + 2]])
        .collect();
    let commands: Vec<UpperCommand> = upper[0]
        .iter()
        .map(|rows| {
            let r: [f64; 12] = rows.as_slice().try_into().unwrap();
            UpperCommand::from_rows(ControlMode::VELOCITY_HORIZONTAL, &r)
        })
        .collect();
    let mut swarm = MotionSwarm::new(
        MotionModelKind::Quadcopter,
        &MotionParams::default(),
        &pos,
        &vel,
    );
    let mut obs = vec![AgentObservation::default(); N_DRONES];
    const STEPS: usize = 160_400;
    let t0 = CpuClock::now();
    swarm.bottom_control(true, &commands, DT_S);
    for _ in 0..STEPS {
        swarm.bottom_control(false, &commands, DT_S);
        swarm.step(DT_S);
    }
    let control_step = t0.elapsed_s();
    let t1 = CpuClock::now();
    for _ in 0..STEPS {
        swarm.observe(&mut obs);
        std::hint::black_box(&obs);
    }
    let observe = t1.elapsed_s();
    let per = |s: f64| s * 1e9 / (STEPS * N_DRONES) as f64;
    eprintln!(
        "64 drones x {STEPS} steps: bottom_control + step {control_step:.3} s {} ({:.1} ns/drone-step), \
         observe {:.1} ns/drone-step",
        t0.kind(),
        per(control_step),
        per(observe)
    );
    swarm.observe(&mut obs);
    assert!(
        obs.iter()
            .all(|o| o.position_m.iter().all(|x| x.is_finite()))
    );
    assert!(
        per(control_step) < 100.0,
        "too slow: {:.1} ns/drone-step",
        per(control_step)
    );
}

/// This thread's CPU time (Linux `/proc/thread-self/schedstat`), else wall-clock time.
struct CpuClock {
    cpu_ns: Option<u64>,
    wall: std::time::Instant,
}

impl CpuClock {
    fn cpu_ns() -> Option<u64> {
        let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
        s.split_whitespace().next()?.parse().ok()
    }

    fn now() -> Self {
        Self {
            cpu_ns: Self::cpu_ns(),
            wall: std::time::Instant::now(),
        }
    }

    fn kind(&self) -> &'static str {
        if self.cpu_ns.is_some() { "CPU" } else { "wall" }
    }

    fn elapsed_s(&self) -> f64 {
        match (self.cpu_ns, Self::cpu_ns()) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }
}
