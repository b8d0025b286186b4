//! The desired direction of one agent from its zones (spec §2.3 steps 1–5).

use coflyers_abi::AgentObservation;
use coflyers_neighbours::{FieldOfView, Space};

use crate::params::Params;
use crate::vec3::{V3, add, dot, norm, scale, unit_or_zero};

/// Desired direction of agent `i` before noise. `headings[j]` = V̂_j = v_j/(|v_j| + 1e-8).
///
/// Zones need visibility (angle to the neighbour < alpha of V̂_i): repulsion `d < r_r`,
/// orientation `r_r ≤ d < r_o`, attraction `r_o ≤ d < r_a`; the agent is in none of them.
/// Repulsion wins; otherwise orientation, attraction or their mean; no neighbour keeps V̂_i.
/// With `compat_original` the sums are used raw (as the original); otherwise the orientation
/// sum includes V̂_i (as in the paper), d_o and d_a are normalised before averaging, and the
/// result is a unit vector.
pub(crate) fn direction(
    p: &Params,
    space: &Space,
    agents: &[AgentObservation],
    headings: &[V3],
    i: usize,
) -> V3 {
    let c_i = agents[i].position_m;
    let h_i = headings[i];
    let (mut d_r, mut d_o, mut d_a) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    let (mut n_r, mut n_o, mut n_a) = (0u32, 0u32, 0u32);
    let fov = FieldOfView::new(p.alpha);
    let h_norm = norm(h_i);
    // Squared-distance prefilter with a margin; the exact test `d < r_a` follows.
    let far_sq = p.r_a * p.r_a * (1.0 + 1e-12);
    for (j, a) in agents.iter().enumerate() {
        if j == i {
            continue;
        }
        let r = space.offset(c_i, a.position_m);
        let d2 = dot(r, r);
        if d2 > far_sq {
            continue;
        }
        let d = d2.sqrt();
        if d >= p.r_a || !fov.contains_cos(dot(r, h_i) / (d * h_norm)) {
            continue;
        }
        if d < p.r_r {
            d_r = add(d_r, scale(r, -1.0 / d));
            n_r += 1;
        } else if d < p.r_o {
            d_o = add(d_o, headings[j]);
            n_o += 1;
        } else {
            d_a = add(d_a, scale(r, 1.0 / d));
            n_a += 1;
        }
    }
    if p.compat_original {
        return match (n_r > 0, n_o > 0, n_a > 0) {
            (true, _, _) => d_r,
            (false, true, false) => d_o,
            (false, false, true) => d_a,
            (false, true, true) => scale(add(d_o, d_a), 0.5),
            (false, false, false) => h_i,
        };
    }
    let d = match (n_r > 0, n_o > 0, n_a > 0) {
        (true, _, _) => d_r,
        (false, true, false) => add(d_o, h_i),
        (false, false, true) => d_a,
        (false, true, true) => scale(add(unit_or_zero(add(d_o, h_i)), unit_or_zero(d_a)), 0.5),
        (false, false, false) => h_i,
    };
    let u = unit_or_zero(d);
    if norm(u) > 0.0 { u } else { unit_or_zero(h_i) }
}
