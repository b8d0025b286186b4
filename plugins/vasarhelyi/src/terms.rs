//! The four velocity terms of one agent and their capped sum (spec §2.1).

use coflyers_abi::{Input, RandomSource};

use crate::braking::braking_speed;
use crate::params::Params;
use coflyers_neighbours::{Grid2, in_index_order};

/// Half-width of the terrain window searched for terrain shills, m (the original's 5 m).
const TERRAIN_WINDOW_M: f64 = 5.0;

#[inline]
fn norm2(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// 3-D norm; with a zero third component it equals [`norm2`] bit for bit.
#[inline]
fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// `a − b`, with the vertical component dropped in 2-D.
#[inline]
fn sub(a: [f64; 3], b: [f64; 3], dim3: bool) -> [f64; 3] {
    [
        a[0] - b[0],
        a[1] - b[1],
        if dim3 { a[2] - b[2] } else { 0.0 },
    ]
}

/// Desired velocity of agent `i` (vertical component 0 in 2-D).
///
/// Candidates come from the grids; each is then tested with the exact definition and summed in
/// ascending index order, so the result equals the all-pairs computation bit for bit. The grids
/// are horizontal: a 3-D distance is never below the horizontal one, so the horizontal query
/// with the same cutoff still returns every pair that can act.
#[allow(clippy::too_many_arguments)]
pub fn desired_velocity(
    p: &Params,
    input: &Input<'_>,
    i: usize,
    v_all_max: f64,
    agents: &Grid2,
    shills: &Grid2,
    candidates: &mut Vec<u32>,
    random: &mut RandomSource,
) -> [f64; 3] {
    let d3 = p.dim3;
    let me = input.own(i);
    let pos = [me.position_m[0], me.position_m[1]];
    let pos3 = me.position_m;
    let vel = sub(me.velocity_mps, [0.0; 3], d3);
    let speed = norm3(vel);

    // Self-propulsion. A resting agent picks a direction from the host stream, as the original
    // does with rand(2,1) (first quadrant only, bug #23; kept so reference streams line up);
    // in 3-D with rand(3,1).
    let flock = if speed == 0.0 {
        let u = [
            random.uniform(),
            random.uniform(),
            if d3 { random.uniform() } else { 0.0 },
        ];
        let nu = norm3(u);
        if nu > 0.0 {
            [
                p.v_flock * u[0] / nu,
                p.v_flock * u[1] / nu,
                p.v_flock * u[2] / nu,
            ]
        } else {
            [0.0; 3]
        }
    } else {
        [
            p.v_flock * vel[0] / speed,
            p.v_flock * vel[1] / speed,
            p.v_flock * vel[2] / speed,
        ]
    };

    // Neighbours: repulsion and alignment.
    let mut rep = [0.0; 3];
    let mut frict = [0.0; 3];
    let n = input.agents.len();
    let cutoff = p.neighbour_cutoff(speed, v_all_max);
    // Beyond the cutoff no term can contribute: skip those pairs before taking a square root.
    let cutoff_sq = cutoff * cutoff;
    candidates.clear();
    agents.query(pos, cutoff, candidates);
    in_index_order(candidates, n);
    for &j in candidates.iter() {
        let j = j as usize;
        if j == i || !input.hears(i, j) {
            continue;
        }
        let other = &input.agents[j];
        let r_ij = sub(pos3, other.position_m, d3);
        if r_ij[0] * r_ij[0] + r_ij[1] * r_ij[1] + r_ij[2] * r_ij[2] > cutoff_sq {
            continue;
        }
        let d = norm3(r_ij);
        if d >= p.r_com || d.is_nan() {
            continue;
        }
        if d < p.r_rep_0 {
            let k = p.p_rep * (p.r_rep_0 - d) / d;
            for a in 0..3 {
                rep[a] += k * r_ij[a];
            }
        }
        let v_ij = sub(vel, other.velocity_mps, d3);
        let dv = norm3(v_ij);
        let allowed = p
            .v_frict
            .max(braking_speed(d - p.r_frict_0, p.a_frict, p.p_frict));
        if dv > allowed {
            let k = (dv - allowed) / dv;
            for a in 0..3 {
                frict[a] += k * v_ij[a];
            }
        }
    }
    frict = frict.map(|f| -p.c_frict * f);

    // Shill agents (walls, obstacles), then terrain shills in the original's order.
    let mut shill = [0.0; 3];
    let mut add_shill = |q: [f64; 3], e: [f64; 3]| {
        let d = norm3(sub(pos3, q, d3));
        if d >= p.r_com || d.is_nan() {
            return;
        }
        let allowed = braking_speed(d - p.r_shill_0, p.a_shill, p.p_shill);
        let u = sub(
            vel,
            [p.v_shill * e[0], p.v_shill * e[1], p.v_shill * e[2]],
            d3,
        );
        let du = norm3(u);
        if du > allowed {
            let k = (du - allowed) / du;
            for a in 0..3 {
                shill[a] -= k * u[a];
            }
        }
    };
    candidates.clear();
    shills.query(pos, p.shill_cutoff(speed), candidates);
    in_index_order(candidates, input.env.shills.len());
    for &s in candidates.iter() {
        let sh = &input.env.shills[s as usize];
        add_shill(sh.position_m, sh.direction);
    }
    if let Some(t) = input.env.terrain {
        let (x0, y0) = (t.origin_m[0], t.origin_m[1]);
        let (dx, dy) = (t.cell_m[0], t.cell_m[1]);
        // 1-based indices as in the original; cell (r, c) sits at (c·dx + x0, r·dy + y0).
        let r_sub = ((pos[1] - y0) / dy).floor();
        let c_sub = ((pos[0] - x0) / dx).floor();
        let (hr, hc) = (
            (TERRAIN_WINDOW_M / dy).floor(),
            (TERRAIN_WINDOW_M / dx).floor(),
        );
        let clip = |v: f64, n: usize| v.max(1.0).min(n as f64) as usize;
        let (r_lo, r_hi) = (clip(r_sub - hr, t.rows), clip(r_sub + hr, t.rows));
        let (c_lo, c_hi) = (clip(c_sub - hc, t.cols), clip(c_sub + hc, t.cols));
        let z = me.position_m[2];
        if t.rows > 0 && t.cols > 0 && r_sub.is_finite() && c_sub.is_finite() {
            for c in c_lo..=c_hi {
                for r in r_lo..=r_hi {
                    if t.height_m(r - 1, c - 1) > z {
                        let q = [c as f64 * dx + x0, r as f64 * dy + y0];
                        let off = [pos[0] - q[0], pos[1] - q[1]];
                        let n = norm2(off);
                        // An agent exactly on a cell centre has no direction (the original: NaN).
                        // A terrain shill pushes horizontally, at the agent's height.
                        if n > 0.0 {
                            add_shill([q[0], q[1], pos3[2]], [off[0] / n, off[1] / n, 0.0]);
                        }
                    }
                }
            }
        }
    }

    let mut v = [0.0; 3];
    for a in 0..3 {
        v[a] = flock[a] + rep[a] + frict[a] + shill[a];
    }
    let nv = norm3(v);
    if nv > p.v_max {
        v = v.map(|x| x * p.v_max / nv);
    }
    v
}
