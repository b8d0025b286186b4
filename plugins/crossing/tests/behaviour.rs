//! `crossing` declares the XML's parameters with its defaults, flies the template's behaviour
//! (mean heading at `v_flock`, hold `height`), and steps without allocating.

use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, ControlMode, Env, Input, RandomSource, SwarmAlgorithm,
    UpperCommand,
};
use coflyers_testkit::{CountingAllocator, step_allocations};
use crossing::{Crossing, HEIGHT, PARAMS, V_FLOCK};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn env() -> Env<'static> {
    Env {
        arena: ArenaView::default(),
        shills: &[],
        obstacles: &[],
        faces: &[],
        terrain: None,
    }
}

fn defaults() -> Vec<f64> {
    PARAMS.iter().map(|p| p.default).collect()
}

fn name(i: usize) -> &'static str {
    // SAFETY: 'static strings of this crate's own table.
    unsafe { PARAMS[i].name.as_str() }
}

fn agent(p: [f64; 3], v: [f64; 2]) -> AgentObservation {
    AgentObservation {
        position_m: p,
        velocity_mps: [v[0], v[1], 0.0],
        ..Default::default()
    }
}

#[test]
fn declares_the_xml_parameters_with_their_defaults() {
    let expected = [
        ("r_com", 4.0),
        ("k", 3.0),
        ("r_rep", 1.0),
        ("p_rep", 0.6),
        ("r_att", 1.0),
        ("p_att", 0.6),
        ("r_safe", 0.4),
        ("v_flock", 0.2),
        ("r_visual", 0.4),
        ("p_visual", 20.0),
        ("dir_task", 0.0),
        ("flag_agds", 1.0),
        ("r_agds", 1.0),
        ("r_safe_agds", 0.2),
        ("x_finish", 1.0),
        ("x_stop", 2.5),
        ("height", 0.7),
        ("v_max", 0.25),
    ];
    assert_eq!(PARAMS.len(), expected.len());
    for (i, (n, d)) in expected.iter().enumerate() {
        assert_eq!(name(i), *n);
        assert_eq!(PARAMS[i].default, *d, "{n}");
        assert!(PARAMS[i].lower <= *d && *d <= PARAMS[i].upper, "{n}");
    }
    assert_eq!(name(V_FLOCK), "v_flock");
    assert_eq!(name(HEIGHT), "height");
}

#[test]
fn flies_along_the_mean_heading_at_the_templates_speed_and_height() {
    let agents = [
        agent([0.0, 0.0, 0.3], [0.3, 0.1]),
        agent([2.0, -1.0, 1.2], [0.1, 0.3]),
        agent([-1.0, 4.0, 0.0], [0.0, 0.0]),
    ];
    let mut values = defaults();
    values[V_FLOCK] = 0.5;
    values[HEIGHT] = 1.25;
    // Every parameter is unused, v_flock and height included (the original's template).
    values[0] = 99.0;
    values[9] = 0.0;
    let mut p = Crossing::create(&values, Capacity::default()).unwrap();
    let mut out = [UpperCommand::default(); 3];
    let input = Input {
        time_s: 0.0,
        dt_s: 0.1,
        agents: &agents,
        own: &[],
        heard: None,
        env: env(),
        lidar: None,
    };
    p.step(&input, &mut RandomSource::none(), &mut out).unwrap();
    // Mean velocity (0.4, 0.4)/3: heading (1, 1)/√2.
    let s = crossing::SPEED_MPS / 2f64.sqrt();
    for (a, c) in agents.iter().zip(&out) {
        assert_eq!(c.mode, ControlMode::VELOCITY_HORIZONTAL);
        assert!((c.velocity_mps[0] - s).abs() < 1e-15, "{c:?}");
        assert!((c.velocity_mps[1] - s).abs() < 1e-15, "{c:?}");
        assert_eq!(c.velocity_mps[2], 0.0);
        assert_eq!(
            c.position_m,
            [a.position_m[0], a.position_m[1], crossing::ALTITUDE_M]
        );
    }
    // A swarm at rest gets no horizontal velocity.
    let still = [agent([0.0; 3], [0.0, 0.0]); 2];
    let input = Input {
        agents: &still,
        own: &[],
        heard: None,
        ..input
    };
    let mut out = [UpperCommand::default(); 2];
    p.step(&input, &mut RandomSource::none(), &mut out).unwrap();
    assert!(out.iter().all(|c| c.velocity_mps == [0.0; 3]));
}

#[test]
fn too_few_parameters_is_an_error() {
    assert!(Crossing::create(&[0.2; 5], Capacity::default()).is_err());
}

#[test]
fn step_does_not_allocate() {
    let n = 50;
    let mut agents: Vec<AgentObservation> = (0..n)
        .map(|i| agent([i as f64, 0.0, 0.0], [0.1 + 0.01 * i as f64, 0.05]))
        .collect();
    let mut p = Crossing::create(
        &defaults(),
        Capacity {
            max_agents: n,
            max_shills: 0,
        },
    )
    .unwrap();
    let allocs = step_allocations(&mut p, &mut agents, env(), 500, 0.1, |a, c| {
        a.position_m[0] += 0.1 * c.velocity_mps[0];
        a.position_m[1] += 0.1 * c.velocity_mps[1];
        a.velocity_mps = c.velocity_mps;
    });
    assert_eq!(allocs, 0);
}
