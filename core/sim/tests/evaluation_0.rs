//! evaluation_0: per-step metrics on hand-made swarms, the exact fast pair metrics against
//! all pairs, the fitness formula, and no allocation per step.

use std::time::Instant;

use coflyers_abi::observation::AgentObservation;
use coflyers_sim::evaluation::Evaluation0;
use coflyers_sim::evaluation::params::Evaluation0Params;
use coflyers_sim::map::Map;
use coflyers_sim::scenario::MapParams;

#[global_allocator]
static GLOBAL: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

use coflyers_testkit::allocations;

use coflyers_testkit::SplitMix64 as Rng;

fn agent(p: [f64; 3], v: [f64; 3]) -> AgentObservation {
    AgentObservation {
        position_m: p,
        velocity_mps: v,
        ..AgentObservation::default()
    }
}

fn params() -> Evaluation0Params {
    Evaluation0Params::default() // v_flock 0.2, r_coll 0.4, a_tol 3e-5
}

fn default_map() -> Map {
    Map::from_params(&MapParams::default()).unwrap()
}

fn eval(agents: &[AgentObservation], map: &Map) -> [f64; 5] {
    let mut e = Evaluation0::new(&params(), agents.len());
    let nudges = vec![[0.5, 0.5]; agents.len()];
    let mut out = [f64::NAN; 5];
    e.evaluate(agents, map, &nudges, &mut out);
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

#[test]
fn aligned_swarm_has_full_correlation_and_known_speed() {
    let agents: Vec<_> = (0..4)
        .map(|k| agent([-9.0 + 5.0 * k as f64, 1.0, 1.0], [0.2, 0.0, 0.5]))
        .collect();
    let [corr, vel, coll, wall, mnd] = eval(&agents, &default_map());
    assert!(close(corr, 1.0), "{corr}");
    assert!(close(vel, 1.0), "{vel}");
    assert_eq!(coll, 0.0);
    assert_eq!(wall, 0.0);
    assert!(close(mnd, 0.4 / 5.0), "{mnd}");
}

#[test]
fn perpendicular_and_opposite_headings_and_mean_speed() {
    let map = default_map();
    let perpendicular = [
        agent([0.0, 0.0, 1.0], [0.1, 0.0, 0.0]),
        agent([3.0, 0.0, 1.0], [0.0, 0.3, 0.0]),
    ];
    let [corr, vel, ..] = eval(&perpendicular, &map);
    assert!(close(corr, 0.0), "{corr}");
    assert!(close(vel, (0.1 + 0.3) / 2.0 / 0.2), "{vel}");
    let opposite = [
        agent([0.0, 0.0, 1.0], [0.2, 0.0, 0.0]),
        agent([3.0, 0.0, 1.0], [-0.4, 0.0, 0.0]),
    ];
    let [corr, vel, ..] = eval(&opposite, &map);
    assert!(close(corr, -1.0), "{corr}");
    assert!(close(vel, 1.5), "{vel}");
}

#[test]
fn one_close_pair_sets_collision_fraction_and_mnd() {
    // Horizontal distances only: the pair differs by 1 m in height.
    let agents = [
        agent([0.0, 0.0, 0.5], [0.1, 0.0, 0.0]),
        agent([0.3, 0.0, 1.5], [0.1, 0.0, 0.0]),
        agent([5.0, 5.0, 1.0], [0.1, 0.0, 0.0]),
    ];
    let [_, _, coll, _, mnd] = eval(&agents, &default_map());
    assert!(close(coll, 1.0 / 3.0), "{coll}");
    assert!(close(mnd, 0.4 / 0.3), "{mnd}");
}

#[test]
fn wall_fraction_counts_near_faces_and_out_of_map() {
    let agents = [
        agent([0.0, 0.0, 1.0], [0.1, 0.0, 0.0]),  // free
        agent([14.9, 3.0, 1.0], [0.1, 0.0, 0.0]), // 0.1 m from the x = 15 wall
        agent([-3.0, 3.0, 0.1], [0.1, 0.0, 0.0]), // 0.1 m above the floor
        agent([17.0, 3.0, 1.0], [0.1, 0.0, 0.0]), // out of map, 1.85 m from any face
    ];
    let [.., wall, _] = eval(&agents, &default_map());
    assert_eq!(wall, 0.75);
    // 0.2 m = r_coll/2 is not "within".
    let edge = [
        agent([0.0, 0.0, 1.0], [0.1, 0.0, 0.0]),
        agent([-3.0, 3.0, 0.25], [0.1, 0.0, 0.0]),
    ];
    assert_eq!(eval(&edge, &default_map())[3], 0.0);
    // No map: everyone is out of map (the original's phi_wall = 1).
    assert_eq!(eval(&agents, &Map::empty())[3], 1.0);
}

#[test]
fn single_agent_and_agent_at_rest() {
    let map = default_map();
    let one = [agent([0.0, 0.0, 1.0], [0.0, 0.1, 0.0])];
    let [corr, vel, coll, wall, mnd] = eval(&one, &map);
    assert!(close(corr, 1.0));
    assert!(close(vel, 0.5));
    assert_eq!((coll, wall, mnd), (0.0, 0.0, 0.0));
    // At rest the 1e-20 nudge gives a heading instead of 0/0.
    let mut e = Evaluation0::new(&params(), 1);
    let mut out = [0.0; 5];
    e.evaluate(
        &[agent([0.0, 0.0, 1.0], [0.0; 3])],
        &map,
        &[[1.0, 0.0]],
        &mut out,
    );
    assert!(close(out[0], 1.0), "{out:?}");
    assert!(out[1] > 0.0 && out[1] < 1e-18, "{out:?}");
    assert!(out.iter().all(|v| v.is_finite()));
}

/// All-pairs reference of (phi_coll, phi_mnd).
fn brute_pairs(agents: &[AgentObservation], r: f64) -> (f64, f64) {
    let n = agents.len();
    if n < 2 {
        return (0.0, 0.0);
    }
    let (mut count, mut min) = (0u64, f64::INFINITY);
    for i in 0..n {
        for j in i + 1..n {
            let (p, q) = (agents[i].position_m, agents[j].position_m);
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            let d = (dx * dx + dy * dy).sqrt();
            count += u64::from(d < r);
            min = min.min(d);
        }
    }
    (count as f64 / (n * (n - 1) / 2) as f64, r / min)
}

#[test]
fn pair_metrics_equal_all_pairs_on_random_swarms() {
    let map = Map::empty();
    let mut rng = Rng(11);
    let mut e = Evaluation0::new(&params(), 8);
    for case in 0..400 {
        let n = [1, 2, 3, 4, 5, 7, 16, 64, 257, 1000][case % 10];
        let kind = case / 10 % 5;
        let agents: Vec<AgentObservation> = (0..n)
            .map(|k| {
                let p = match kind {
                    // Uniform in a box scaled with N.
                    0 => {
                        let l = (n as f64).sqrt() * 1.5;
                        [rng.uniform(-l, l), rng.uniform(-l, l), 1.0]
                    }
                    // Dense cluster: many pairs closer than r_coll.
                    1 => [rng.uniform(0.0, 2.0), rng.uniform(0.0, 2.0), 1.0],
                    // A line at constant x (worst case of a plain x sweep).
                    2 => [3.0, rng.uniform(-20.0, 20.0), 1.0],
                    // Lattice with exact duplicates and exact r_coll spacings.
                    3 => [(k % 5) as f64 * 0.4, (k / 5 % 4) as f64 * 0.2, 1.0],
                    // Quantised coordinates: many ties in x and y.
                    _ => [
                        (rng.uniform(0.0, 20.0)).floor() * 0.1,
                        (rng.uniform(0.0, 20.0)).floor() * 0.1,
                        1.0,
                    ],
                };
                agent(p, [0.1, 0.0, 0.0])
            })
            .collect();
        let nudges = vec![[0.0, 0.0]; n];
        let mut out = [0.0; 5];
        e.evaluate(&agents, &map, &nudges, &mut out);
        let (coll, mnd) = brute_pairs(&agents, 0.4);
        assert_eq!(out[2], coll, "case {case} (n {n}, kind {kind})");
        assert_eq!(out[4], mnd, "case {case} (n {n}, kind {kind})");
    }
}

#[test]
fn pair_metrics_stay_exact_when_the_swarm_spreads_or_contracts() {
    // The sweep's reach follows the previous step's minimum distance; a swarm that suddenly
    // spreads out (nothing within the reach) or contracts must still give the exact values.
    let map = Map::empty();
    let mut rng = Rng(17);
    let base: Vec<[f64; 2]> = (0..200)
        .map(|_| [rng.uniform(0.0, 10.0), rng.uniform(0.0, 10.0)])
        .collect();
    let mut e = Evaluation0::new(&params(), 200);
    for scale in [1.0, 1.0, 30.0, 30.0, 0.05, 1.0, 1000.0, 0.001, 0.001] {
        let agents: Vec<_> = base
            .iter()
            .map(|p| agent([p[0] * scale, p[1] * scale, 1.0], [0.1, 0.0, 0.0]))
            .collect();
        let mut out = [0.0; 5];
        e.evaluate(&agents, &map, &vec![[0.0, 0.0]; 200], &mut out);
        let (coll, mnd) = brute_pairs(&agents, 0.4);
        assert_eq!((out[2], out[4]), (coll, mnd), "scale {scale}");
    }
}

#[test]
fn fitness_formula_on_hand_values() {
    let p = params();
    // Ideal flight: speed 1, full order, no collision, no wall.
    let (f, means) = Evaluation0::average(&[[1.0, 1.0, 0.0, 0.0, 0.3]; 3], &p);
    assert_eq!(f, 0.0);
    assert_eq!(means, [1.0, 1.0, 0.0, 0.0, 0.3]);
    // A collision fraction equal to a_tol quarters the product.
    let (f, _) = Evaluation0::average(&[[1.0, 1.0, 3e-5, 0.0, 0.0]], &p);
    assert!(close(f, 0.75), "{f}");
    // So does a wall fraction equal to a_tol; both together give 1/16.
    let (f, _) = Evaluation0::average(&[[1.0, 1.0, 3e-5, 3e-5, 0.0]], &p);
    assert!(close(f, 1.0 - 1.0 / 16.0), "{f}");
    // Means over all rows, the t = 0 row included.
    let rows = [[0.5, 0.8, 0.0, 0.0, 0.0], [1.0, 1.2, 6e-5, 0.0, 0.0]];
    let (f, means) = Evaluation0::average(&rows, &p);
    assert!(close(means[0], 0.75) && close(means[1], 1.0) && close(means[2], 3e-5));
    assert!(close(f, 1.0 - 1.0 * 0.25 * 0.75), "{f}");
    // H(0) = 1/2 times 0, and negative order: no reward.
    assert_eq!(
        Evaluation0::average(&[[1.0, 0.0, 0.0, 0.0, 0.0]], &p).0,
        1.0
    );
    assert_eq!(
        Evaluation0::average(&[[-0.5, 1.0, 0.0, 0.0, 0.0]], &p).0,
        1.0
    );
    // Uncapped speed makes F negative.
    assert!(close(
        Evaluation0::average(&[[1.0, 1.2, 0.0, 0.0, 0.0]], &p).0,
        -0.2
    ));
}

fn grid_swarm(n: usize, spacing: f64, rng: &mut Rng) -> Vec<AgentObservation> {
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|k| {
            let p = [
                (k % side) as f64 * spacing - 13.2 + rng.uniform(-0.3, 0.3),
                (k / side) as f64 * spacing - 6.3 + rng.uniform(-0.3, 0.3),
                rng.uniform(0.5, 1.5),
            ];
            agent(p, [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0])
        })
        .collect()
}

fn spread_swarm(n: usize, half: f64, rng: &mut Rng) -> Vec<AgentObservation> {
    let side = (n as f64).sqrt().ceil() as usize;
    let cell = 2.0 * half / side as f64;
    (0..n)
        .map(|k| {
            let p = [
                -half + ((k % side) as f64 + rng.uniform(0.1, 0.9)) * cell,
                -half + ((k / side) as f64 + rng.uniform(0.1, 0.9)) * cell,
                rng.uniform(0.05, 1.95),
            ];
            agent(p, [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.0])
        })
        .collect()
}

#[test]
fn evaluate_does_not_allocate() {
    let map = default_map();
    let mut rng = Rng(5);
    let agents = grid_swarm(64, 1.8, &mut rng);
    let nudges = vec![[0.3, 0.7]; 64];
    let mut e = Evaluation0::new(&params(), 64);
    let mut out = [0.0; 5];
    // The counter sees this thread's allocations.
    let probe = allocations();
    std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > probe);
    let before = allocations();
    for _ in 0..10 {
        e.evaluate(&agents, &map, &nudges, &mut out);
        assert!(!map.out_of_map([0.0, 0.0, 1.0]));
        assert!(map.min_face_distance([14.0, 0.0, 1.0], 2.0).is_finite());
        assert!(!map.collides([0.0, 0.0, 1.0], 0.2));
    }
    assert_eq!(allocations() - before, 0);
}

/// Cost of one evaluate() for 64 agents and for 4096 agents in a proportionally larger arena.
/// Run with `cargo test --release -p coflyers-sim --test evaluation_0 -- --ignored --nocapture`.
#[test]
#[ignore = "timing; run in release"]
fn evaluate_cost() {
    let mut rng = Rng(9);
    for (n, half) in [(64usize, 15.0), (1024, 60.0), (4096, 120.0)] {
        // A grid over the whole arena (which grows with the swarm), some agents near the walls,
        // floor or ceiling.
        let map = Map::from_params(&MapParams {
            x_range: Some([-half, half]),
            y_range: Some([-half, half]),
            ..MapParams::default()
        })
        .unwrap();
        let agents = spread_swarm(n, half, &mut rng);
        let nudges = vec![[0.3, 0.7]; n];
        let mut e = Evaluation0::new(&params(), n);
        let mut out = [0.0; 5];
        let reps = 100_000 / n;
        // Best of 5 batches: the machine is shared.
        let per_call = (0..5)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..reps {
                    e.evaluate(&agents, &map, &nudges, &mut out);
                }
                t.elapsed().as_secs_f64() / reps as f64
            })
            .fold(f64::INFINITY, f64::min);
        println!("N = {n}: {:.2} us per evaluate()", per_call * 1e6);
        // Budget: 20 us per call for 64 agents (4011 calls: 0.08 s of the run's 0.5 s), and
        // no worse than N log N beyond.
        let budget = 20e-6 * (n as f64 / 64.0) * ((n as f64).log2() / 6.0);
        assert!(per_call < budget, "{per_call} s per call, budget {budget}");
    }
}
