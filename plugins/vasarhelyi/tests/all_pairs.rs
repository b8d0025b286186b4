//! The grid-accelerated plugin equals a straightforward all-pairs implementation of the
//! spec's formulas, bit for bit, on swarms where every term is active.

mod common;

use coflyers_abi::{AgentObservation, ControlMode, ShillAgent};
use vasarhelyi::{Params, braking_speed};

/// All-pairs desired velocity written directly from the spec (§2.1), no cutoffs.
fn brute(p: &Params, agents: &[AgentObservation], shills: &[ShillAgent], i: usize) -> [f64; 2] {
    let me = &agents[i];
    let (x, v) = (
        [me.position_m[0], me.position_m[1]],
        [me.velocity_mps[0], me.velocity_mps[1]],
    );
    let n2 = |a: [f64; 2]| (a[0] * a[0] + a[1] * a[1]).sqrt();
    let s = n2(v);
    let flock = [p.v_flock * v[0] / s, p.v_flock * v[1] / s];
    let (mut rep, mut fr, mut sh) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for (j, o) in agents.iter().enumerate() {
        let r = [x[0] - o.position_m[0], x[1] - o.position_m[1]];
        let d = n2(r);
        if j == i || d >= p.r_com {
            continue;
        }
        if d < p.r_rep_0 {
            let k = p.p_rep * (p.r_rep_0 - d) / d;
            rep = [rep[0] + k * r[0], rep[1] + k * r[1]];
        }
        let vij = [v[0] - o.velocity_mps[0], v[1] - o.velocity_mps[1]];
        let dv = n2(vij);
        let m = p
            .v_frict
            .max(braking_speed(d - p.r_frict_0, p.a_frict, p.p_frict));
        if dv > m {
            let k = (dv - m) / dv;
            fr = [fr[0] + k * vij[0], fr[1] + k * vij[1]];
        }
    }
    fr = [-p.c_frict * fr[0], -p.c_frict * fr[1]];
    for q in shills {
        let d = n2([x[0] - q.position_m[0], x[1] - q.position_m[1]]);
        if d >= p.r_com {
            continue;
        }
        let m = braking_speed(d - p.r_shill_0, p.a_shill, p.p_shill);
        let u = [
            v[0] - p.v_shill * q.direction[0],
            v[1] - p.v_shill * q.direction[1],
        ];
        let du = n2(u);
        if du > m {
            let k = (du - m) / du;
            sh = [sh[0] - k * u[0], sh[1] - k * u[1]];
        }
    }
    let mut out = [
        flock[0] + rep[0] + fr[0] + sh[0],
        flock[1] + rep[1] + fr[1] + sh[1],
    ];
    let nv = n2(out);
    if nv > p.v_max {
        out = [out[0] * p.v_max / nv, out[1] * p.v_max / nv];
    }
    out
}

fn check(n: usize, half: f64, values: &[f64], seed: u64) {
    let p = Params::from_values(values).unwrap();
    let agents = common::swarm(n, half, seed);
    let shills = common::square_shills(half + 0.3, 0.1);
    let env = common::env(&shills, half);
    let mut inst = common::instance(values, n, shills.len());
    let out = common::step(&mut inst, &agents, &env);
    let mut active = [0usize; 3];
    for i in 0..n {
        let b = brute(&p, &agents, &shills, i);
        assert_eq!(out[i].mode, ControlMode::VELOCITY_HORIZONTAL);
        assert_eq!(
            out[i].position_m,
            [agents[i].position_m[0], agents[i].position_m[1], p.height]
        );
        assert_eq!(
            [
                out[i].velocity_mps[0].to_bits(),
                out[i].velocity_mps[1].to_bits()
            ],
            [b[0].to_bits(), b[1].to_bits()],
            "agent {i}: grid {:?} vs all-pairs {b:?}",
            out[i].velocity_mps
        );
        let speed = (out[i].velocity_mps[0].powi(2) + out[i].velocity_mps[1].powi(2)).sqrt();
        active[(speed >= p.v_max * (1.0 - 1e-12)) as usize] += 1;
    }
    assert!(
        active[0] > 0 && active[1] > 0,
        "both capped and uncapped agents expected: {active:?}"
    );
}

#[test]
fn dense_swarm_matches_all_pairs() {
    check(400, 20.0, &Params::default_values(), 1);
}

#[test]
fn sparse_large_swarm_matches_all_pairs() {
    check(1500, 120.0, &Params::default_values(), 2);
}

#[test]
fn long_range_parameters_match_all_pairs() {
    let mut v = Params::default_values();
    v[0] = 20.0; // r_com
    v[4] = 2.0; // r_frict_0
    v[9] = 3.0; // r_shill_0
    check(300, 15.0, &v, 3);
}
