//! `dim = 3`: the grid-accelerated plugin equals an all-pairs implementation of the same terms
//! on 3-D distances and velocities, bit for bit, and commands a 3-D velocity; `dim` other than
//! 2 or 3 is refused.

mod common;

use coflyers_abi::{AgentObservation, ControlMode, ShillAgent};
use vasarhelyi::{Params, braking_speed};

fn n3(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn minus(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// All-pairs desired velocity from the spec's formulas with 3-D vectors.
fn brute(p: &Params, agents: &[AgentObservation], shills: &[ShillAgent], i: usize) -> [f64; 3] {
    let (x, v) = (agents[i].position_m, agents[i].velocity_mps);
    let s = n3(v);
    let flock = v.map(|c| p.v_flock * c / s);
    let (mut rep, mut fr, mut sh) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for (j, o) in agents.iter().enumerate() {
        let r = minus(x, o.position_m);
        let d = n3(r);
        if j == i || d >= p.r_com {
            continue;
        }
        if d < p.r_rep_0 {
            let k = p.p_rep * (p.r_rep_0 - d) / d;
            for a in 0..3 {
                rep[a] += k * r[a];
            }
        }
        let vij = minus(v, o.velocity_mps);
        let dv = n3(vij);
        let m = p
            .v_frict
            .max(braking_speed(d - p.r_frict_0, p.a_frict, p.p_frict));
        if dv > m {
            let k = (dv - m) / dv;
            for a in 0..3 {
                fr[a] += k * vij[a];
            }
        }
    }
    fr = fr.map(|f| -p.c_frict * f);
    for q in shills {
        let d = n3(minus(x, q.position_m));
        if d >= p.r_com {
            continue;
        }
        let m = braking_speed(d - p.r_shill_0, p.a_shill, p.p_shill);
        let u = minus(v, q.direction.map(|e| p.v_shill * e));
        let du = n3(u);
        if du > m {
            let k = (du - m) / du;
            for a in 0..3 {
                sh[a] -= k * u[a];
            }
        }
    }
    let mut out = [0.0; 3];
    for a in 0..3 {
        out[a] = flock[a] + rep[a] + fr[a] + sh[a];
    }
    let nv = n3(out);
    if nv > p.v_max {
        out = out.map(|c| c * p.v_max / nv);
    }
    out
}

/// A 3-D swarm: the 2-D test swarm spread over 0.2–1.8 m of height with vertical velocities.
fn swarm3(n: usize, half: f64, seed: u64) -> Vec<AgentObservation> {
    let mut r = coflyers_testkit::SplitMix64(seed ^ 0x3d);
    let mut agents = common::swarm(n, half, seed);
    for a in &mut agents {
        a.position_m[2] = 0.2 + 1.6 * r.next_f64();
        a.velocity_mps[2] = (r.next_f64() - 0.5) * 0.4;
    }
    agents
}

/// Shills on the floor and ceiling too, pointing inward.
fn box_shills(half: f64, dr: f64) -> Vec<ShillAgent> {
    let mut s = common::square_shills(half, dr);
    let n = (2.0 * half / dr).round() as usize;
    for a in 0..=n {
        for b in 0..=n {
            let (x, y) = (-half + a as f64 * dr, -half + b as f64 * dr);
            s.push(ShillAgent {
                position_m: [x, y, 0.0],
                direction: [0.0, 0.0, 1.0],
            });
            s.push(ShillAgent {
                position_m: [x, y, 2.0],
                direction: [0.0, 0.0, -1.0],
            });
        }
    }
    s
}

fn check(n: usize, half: f64, values: &mut [f64], seed: u64) {
    values[14] = 3.0;
    let p = Params::from_values(values).unwrap();
    let agents = swarm3(n, half, seed);
    let shills = box_shills(half + 0.3, 0.5);
    let env = common::env(&shills, half);
    let mut inst = common::instance(values, n, shills.len());
    let out = common::step(&mut inst, &agents, &env);
    let mut vertical = 0;
    for i in 0..n {
        let b = brute(&p, &agents, &shills, i);
        assert_eq!(out[i].mode, ControlMode::VELOCITY);
        assert_eq!(out[i].position_m, agents[i].position_m);
        assert_eq!(
            out[i].velocity_mps.map(f64::to_bits),
            b.map(f64::to_bits),
            "agent {i}: grid {:?} vs all-pairs {b:?}",
            out[i].velocity_mps
        );
        vertical += (b[2].abs() > 1e-3) as usize;
    }
    assert!(
        vertical > n / 2,
        "the vertical terms act: {vertical} of {n}"
    );
}

#[test]
fn dense_3d_swarm_matches_all_pairs() {
    check(400, 20.0, &mut Params::default_values(), 1);
}

#[test]
fn long_range_3d_parameters_match_all_pairs() {
    let mut v = Params::default_values();
    v[0] = 20.0; // r_com
    v[4] = 2.0; // r_frict_0
    v[9] = 3.0; // r_shill_0
    check(300, 15.0, &mut v, 3);
}

#[test]
fn dim_must_be_two_or_three() {
    let mut v = Params::default_values();
    v[14] = 2.5;
    let e = Params::from_values(&v).unwrap_err();
    assert!(e.message.contains("dim"), "{}", e.message);
}
