//! The Vicsek rule on hand-made swarms: alignment with neighbours within r_com (self included),
//! the noise draw per agent, the periodic option, the command layout.

use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, ControlMode, Env, Input, RandomSource, RandomStream,
    SwarmAlgorithm, UpperCommand,
};
use vicsek1995::{Params, Vicsek1995};

/// A stream returning a fixed uniform and counting draws.
struct Fixed {
    u: f64,
    uniforms: usize,
    normals: usize,
}

impl RandomStream for Fixed {
    fn uniform(&mut self) -> f64 {
        self.uniforms += 1;
        self.u
    }
    fn normal(&mut self) -> f64 {
        self.normals += 1;
        0.0
    }
}

fn agent(p: [f64; 2], v: [f64; 2]) -> AgentObservation {
    AgentObservation {
        position_m: [p[0], p[1], 1.3],
        velocity_mps: [v[0], v[1], 0.7],
        ..Default::default()
    }
}

fn run(
    values: &[f64],
    agents: &[AgentObservation],
    periodic: u32,
    u: f64,
) -> (Vec<UpperCommand>, Fixed) {
    let mut plugin = Vicsek1995::create(
        values,
        Capacity {
            max_agents: agents.len(),
            max_shills: 0,
        },
    )
    .unwrap();
    let env = Env {
        arena: ArenaView {
            min_m: [0.0; 3],
            max_m: [10.0, 10.0, 2.0],
            walled_axes: 7,
            periodic_axes: periodic,
        },
        shills: &[],
        obstacles: &[],
        faces: &[],
        terrain: None,
    };
    let input = Input {
        time_s: 0.0,
        dt_s: 0.1,
        agents,
        own: &[],
        heard: None,
        env,
        lidar: None,
    };
    let mut stream = Fixed {
        u,
        uniforms: 0,
        normals: 0,
    };
    let mut random = RandomSource::lend(&mut stream);
    let mut out = vec![UpperCommand::default(); agents.len()];
    plugin.step(&input, &mut random, &mut out).unwrap();
    (out, stream)
}

fn values(r_com: f64, v_flock: f64, eta: f64, periodic: f64) -> Vec<f64> {
    vec![r_com, v_flock, eta, periodic]
}

#[test]
fn aligns_with_neighbours_including_itself() {
    let agents = [
        agent([1.0, 1.0], [1.0, 0.0]),
        agent([1.5, 1.0], [0.0, 1.0]),
        // 1 m away exactly: outside (strict), so agent 0 sees itself and agent 1 only.
        agent([2.0, 1.0], [-5.0, 0.0]),
        agent([7.0, 7.0], [0.0, -0.2]),
    ];
    let (out, stream) = run(&values(1.0, 0.1, 0.0, 0.0), &agents, 0, 0.9);
    assert_eq!(
        stream.uniforms, 4,
        "one uniform per agent, even with eta = 0"
    );
    assert_eq!(stream.normals, 0);
    let s = 0.1 * std::f64::consts::FRAC_1_SQRT_2;
    let v0 = out[0].velocity_mps;
    assert!(
        (v0[0] - s).abs() < 1e-15 && (v0[1] - s).abs() < 1e-15,
        "{v0:?}"
    );
    // Agent 1 sees all of 0, 1, 2: m = (-4, 1).
    let th = 1f64.atan2(-4.0);
    let v1 = out[1].velocity_mps;
    assert!((v1[0] - 0.1 * th.cos()).abs() < 1e-15 && (v1[1] - 0.1 * th.sin()).abs() < 1e-15);
    // Agent 3 is alone: its own heading.
    let v3 = out[3].velocity_mps;
    assert!(v3[0].abs() < 1e-15 && (v3[1] + 0.1).abs() < 1e-15, "{v3:?}");
    for (c, a) in out.iter().zip(&agents) {
        assert_eq!(c.mode, ControlMode::VELOCITY_HORIZONTAL);
        assert_eq!(c.position_m, [a.position_m[0], a.position_m[1], 1.0]);
        assert_eq!(c.velocity_mps[2], 0.0);
        assert!((c.velocity_mps[0].hypot(c.velocity_mps[1]) - 0.1).abs() < 1e-15);
    }
}

#[test]
fn noise_is_uniform_in_minus_half_eta_to_half_eta() {
    let agents = [agent([5.0, 5.0], [1.0, 0.0])];
    for (u, offset) in [(0.0, -0.75), (0.25, -0.375), (0.5, 0.0), (0.999, 0.7485)] {
        let (out, _) = run(&values(1.0, 2.0, 1.5, 0.0), &agents, 0, u);
        let v = out[0].velocity_mps;
        assert!((v[1].atan2(v[0]) - offset).abs() < 1e-12, "u {u}: {v:?}");
    }
}

#[test]
fn periodic_neighbours_is_optional() {
    let agents = [agent([0.2, 5.0], [1.0, 0.0]), agent([9.9, 5.0], [0.0, 1.0])];
    // Original behaviour (0): the two do not see each other across the seam.
    let (out, _) = run(&values(1.0, 0.1, 0.0, 0.0), &agents, 0b11, 0.5);
    assert!(out[0].velocity_mps[1].abs() < 1e-15);
    // Minimum image (1): they do, and steer to 45°.
    let (out, _) = run(&values(1.0, 0.1, 0.0, 1.0), &agents, 0b11, 0.5);
    for c in &out {
        let v = c.velocity_mps;
        assert!(
            (v[1].atan2(v[0]) - std::f64::consts::FRAC_PI_4).abs() < 1e-12,
            "{v:?}"
        );
    }
}

#[test]
fn parameters_are_checked() {
    assert!(Params::from_values(&[1.0, 0.1, 0.0]).is_err());
    assert!(Params::from_values(&[-1.0, 0.1, 0.0, 0.0]).is_err());
    assert_eq!(Params::default_values(), vec![1.0, 0.1, 0.0, 0.0]);
}

#[test]
fn cancelling_neighbours_keep_the_own_heading() {
    let agents = [agent([5.0, 5.0], [0.0, 0.0]), agent([5.5, 5.0], [0.0, 0.0])];
    let (out, stream) = run(&values(1.0, 0.1, 0.0, 0.0), &agents, 0, 0.5);
    assert_eq!(stream.uniforms, 2);
    assert!(out.iter().all(|c| c.is_finite()));
    assert_eq!(out[0].velocity_mps, [0.1, 0.0, 0.0]);
}
