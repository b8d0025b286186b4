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

/// Desired horizontal velocity of agent `i`.
///
/// Candidates come from the grids; each is then tested with the exact definition and summed in
/// ascending index order, so the result equals the all-pairs computation bit for bit.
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
) -> [f64; 2] {
    let me = input.own(i);
    let pos = [me.position_m[0], me.position_m[1]];
    let vel = [me.velocity_mps[0], me.velocity_mps[1]];
    let speed = norm2(vel);

    // Self-propulsion. A resting agent picks a direction from the host stream, as the original
    // does with rand(2,1) (first quadrant only, bug #23; kept so reference streams line up).
    let flock = if speed == 0.0 {
        let u = [random.uniform(), random.uniform()];
        let nu = norm2(u);
        if nu > 0.0 {
            [p.v_flock * u[0] / nu, p.v_flock * u[1] / nu]
        } else {
            [0.0, 0.0]
        }
    } else {
        [p.v_flock * vel[0] / speed, p.v_flock * vel[1] / speed]
    };

    // Neighbours: repulsion and alignment.
    let mut rep = [0.0; 2];
    let mut frict = [0.0; 2];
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
        let r_ij = [pos[0] - other.position_m[0], pos[1] - other.position_m[1]];
        if r_ij[0] * r_ij[0] + r_ij[1] * r_ij[1] > cutoff_sq {
            continue;
        }
        let d = norm2(r_ij);
        if d >= p.r_com || d.is_nan() {
            continue;
        }
        if d < p.r_rep_0 {
            let k = p.p_rep * (p.r_rep_0 - d) / d;
            rep[0] += k * r_ij[0];
            rep[1] += k * r_ij[1];
        }
        let v_ij = [
            vel[0] - other.velocity_mps[0],
            vel[1] - other.velocity_mps[1],
        ];
        let dv = norm2(v_ij);
        let allowed = p
            .v_frict
            .max(braking_speed(d - p.r_frict_0, p.a_frict, p.p_frict));
        if dv > allowed {
            let k = (dv - allowed) / dv;
            frict[0] += k * v_ij[0];
            frict[1] += k * v_ij[1];
        }
    }
    frict = [-p.c_frict * frict[0], -p.c_frict * frict[1]];

    // Shill agents (walls, obstacles), then terrain shills in the original's order.
    let mut shill = [0.0; 2];
    let mut add_shill = |q: [f64; 2], e: [f64; 2]| {
        let d = norm2([pos[0] - q[0], pos[1] - q[1]]);
        if d >= p.r_com || d.is_nan() {
            return;
        }
        let allowed = braking_speed(d - p.r_shill_0, p.a_shill, p.p_shill);
        let u = [vel[0] - p.v_shill * e[0], vel[1] - p.v_shill * e[1]];
        let du = norm2(u);
        if du > allowed {
            let k = (du - allowed) / du;
            shill[0] -= k * u[0];
            shill[1] -= k * u[1];
        }
    };
    candidates.clear();
    shills.query(pos, p.shill_cutoff(speed), candidates);
    in_index_order(candidates, input.env.shills.len());
    for &s in candidates.iter() {
        let sh = &input.env.shills[s as usize];
        add_shill(
            [sh.position_m[0], sh.position_m[1]],
            [sh.direction[0], sh.direction[1]],
        );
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
                        if n > 0.0 {
                            add_shill(q, [off[0] / n, off[1] / n]);
                        }
                    }
                }
            }
        }
    }

    let mut v = [
        flock[0] + rep[0] + frict[0] + shill[0],
        flock[1] + rep[1] + frict[1] + shill[1],
    ];
    let nv = norm2(v);
    if nv > p.v_max {
        v = [v[0] * p.v_max / nv, v[1] * p.v_max / nv];
    }
    v
}
