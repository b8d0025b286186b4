//! Vicsek et al. (1995) as a coflyers plugin, as the original CoFlyers
//! `Vicsek1995_module_generate_desire` computes it (spec §2.4): each agent steers to the mean
//! (noisy, horizontal) velocity direction of the agents within `r_com` of it, itself included,
//! plus a uniform angular noise in [−eta/2, eta/2), and flies at `v_flock` at 1 m height.
//!
//! Draw order: one uniform per agent, in index order (the original's `rand(1, N)`), even when
//! `eta = 0`, drawn with one `fill_uniform` per step. Like the original, neighbour distances
//! ignore the periodic boundary unless `periodic_neighbours = 1` (bug #22). The heading change
//! is rate-limited by the point-mass-rotation model, not here.
//!
//! A step: the agents are counting-sorted into cells of `r_com` (`cells.rs`), the neighbour
//! velocity sums are taken for groups of eight agents at once (`kernel.rs`: AVX-512, AVX2 or
//! scalar, the same bits), then the headings of all agents (`heading.rs`) and the commands.
//! The range test is exactly `dx² + dy² < squared_bound(r_com)`, i.e. `d < r_com`; the sums
//! run in cell order (deterministic, not index order). With `periodic_neighbours = 1` the sums
//! are taken over all pairs with minimum-image distances, in index order.

mod cells;
mod heading;
mod kernel;
mod params;

use coflyers_abi::{
    AgentObservation, Capacity, ControlMode, Input, ParamSpec, RandomSource, StepError,
    SwarmAlgorithm, UpperCommand, export_plugin,
};
use coflyers_neighbours::{Space, metric, squared_bound};

use cells::Cells;
use coflyers_fastmath::{Level, Simd};
pub use params::{PARAMS, Params};

/// Commanded altitude, m (fixed in the original).
pub const HEIGHT_M: f64 = 1.0;

/// Plugin instance: parameters plus every per-step buffer, sized at create.
pub struct Vicsek1995 {
    params: Params,
    /// The code path of the sums and headings (the best the CPU offers unless a test forces one).
    kernel: Simd,
    /// Agents sorted into cells of r_com each step (plain distances).
    cells: Cells,
    /// The sums by sorted slot.
    scratch: kernel::Scratch,
    /// Neighbour indices of one agent (minimum-image distances, all pairs).
    neighbours: Vec<u32>,
    /// By agent index: neighbour velocity sums (m/s), draws, headings, mean-velocity lengths.
    mx: Vec<f64>,
    my: Vec<f64>,
    draws: Vec<f64>,
    hx: Vec<f64>,
    hy: Vec<f64>,
    len: Vec<f64>,
}

impl SwarmAlgorithm for Vicsek1995 {
    const NAME: &'static str = "vicsek1995";
    const VERSION: &'static str = env!("CARGO_PKG_VERSION");
    const DESCRIPTION: &'static str =
        "Vicsek et al. 1995: align with neighbours within r_com, uniform angular noise eta";
    const PARAMS: &'static [ParamSpec] = &PARAMS;

    fn create(values: &[f64], capacity: Capacity) -> Result<Self, StepError> {
        let n = capacity.max_agents;
        Ok(Self {
            params: Params::from_values(values)?,
            kernel: Simd::detect(),
            cells: Cells::with_capacity(n),
            scratch: kernel::Scratch::with_capacity(n),
            neighbours: vec![0; n],
            mx: vec![0.0; n],
            my: vec![0.0; n],
            draws: vec![0.0; n],
            hx: vec![0.0; n],
            hy: vec![0.0; n],
            len: vec![0.0; n],
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        let agents = input.agents;
        let n = agents.len();
        if n > self.neighbours.len() {
            return Err(StepError::invalid_input(
                "more agents than the capacity given at create",
            ));
        }
        let p = self.params;
        // d < r_com exactly as `sqrt(dx² + dy²) < r_com`, without the root.
        let bound_sq = squared_bound(p.r_com);
        if p.periodic_neighbours && Space::PLANAR.periodic_in(&input.env.arena).is_periodic() {
            self.periodic_sums(input);
        } else {
            self.cells.rebuild(agents, p.r_com, self.kernel);
            kernel::velocity_sums(
                self.kernel,
                &self.cells,
                bound_sq,
                &mut self.scratch,
                &mut self.mx,
                &mut self.my,
            );
        }
        // One uniform per agent in index order (the original's rand(1, N)), also when eta = 0.
        random.fill_uniform(&mut self.draws[..n]);
        heading::headings(
            self.kernel,
            &heading::Inputs {
                mx: &self.mx,
                my: &self.my,
                u: &self.draws[..n],
                eta: p.eta,
            },
            &mut heading::Outputs {
                hx: &mut self.hx,
                hy: &mut self.hy,
                len: &mut self.len,
            },
        );
        let commands = Commands {
            hx: &self.hx,
            hy: &self.hy,
            len: &self.len,
            draws: &self.draws,
            v_flock: p.v_flock,
            eta: p.eta,
        };
        match self.kernel.level() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a `Simd` is only made for a level the CPU supports.
            Level::Avx512 => unsafe { commands.write_avx512(agents, out) },
            _ => commands.write(agents, out),
        }
        Ok(())
    }

    fn set_params(&mut self, values: &[f64]) -> Result<(), StepError> {
        self.params = Params::from_values(values)?;
        Ok(())
    }
}

impl Vicsek1995 {
    /// Forces the code path of the sums and headings (for tests comparing them).
    pub fn set_kernel(&mut self, simd: Simd) {
        self.kernel = simd;
    }

    /// The sums with minimum-image distances on the arena's periodic axes: all pairs, in
    /// ascending index order.
    fn periodic_sums(&mut self, input: &Input<'_>) {
        let space = Space::PLANAR.periodic_in(&input.env.arena);
        let agents = input.agents;
        for (i, a) in agents.iter().enumerate() {
            let k = metric(
                agents,
                a.position_m,
                &space,
                self.params.r_com,
                None,
                &mut self.neighbours,
            );
            let (mut mx, mut my) = (0.0, 0.0);
            for &j in &self.neighbours[..k] {
                mx += agents[j as usize].velocity_mps[0];
                my += agents[j as usize].velocity_mps[1];
            }
            self.mx[i] = mx;
            self.my[i] = my;
        }
    }
}

/// The per-agent results (by agent index) that make the commands.
struct Commands<'a> {
    hx: &'a [f64],
    hy: &'a [f64],
    len: &'a [f64],
    draws: &'a [f64],
    v_flock: f64,
    eta: f64,
}

impl Commands<'_> {
    /// [`Commands::write`] compiled for AVX-512 (wider stores of the commands' zero rows).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn write_avx512(&self, agents: &[AgentObservation], out: &mut [UpperCommand]) {
        self.write(agents, out);
    }

    /// Writes each agent's command: its heading at `v_flock`, or its own heading where the
    /// neighbours' velocities cancel (length not > 0).
    #[inline(always)]
    fn write(&self, agents: &[AgentObservation], out: &mut [UpperCommand]) {
        for (i, (cmd, a)) in out.iter_mut().zip(agents).enumerate() {
            let h = if self.len[i] > 0.0 {
                [self.hx[i], self.hy[i]]
            } else {
                own_heading(a.velocity_mps, (self.draws[i] - 0.5) * self.eta)
            };
            *cmd = UpperCommand {
                mode: ControlMode::VELOCITY_HORIZONTAL,
                position_m: [a.position_m[0], a.position_m[1], HEIGHT_M],
                velocity_mps: [self.v_flock * h[0], self.v_flock * h[1], 0.0],
                ..UpperCommand::default()
            };
        }
    }
}

/// The heading when the neighbours' velocities cancel exactly (the original's would be NaN
/// and the drone would hover on a fault): the agent's own (`own_mps`), turned by `noise_rad`.
/// Rare, so std's trigonometry.
fn own_heading(own_mps: [f64; 3], noise_rad: f64) -> [f64; 2] {
    let theta = own_mps[1].atan2(own_mps[0]) + noise_rad;
    [theta.cos(), theta.sin()]
}

export_plugin!(Vicsek1995);

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_abi::{ArenaView, Env, RandomStream};

    /// A small LCG in [0, 1).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    impl RandomStream for Lcg {
        fn uniform(&mut self) -> f64 {
            self.next()
        }
        fn normal(&mut self) -> f64 {
            0.0
        }
    }

    fn swarm(n: usize, side_m: f64, seed: u64) -> Vec<AgentObservation> {
        let mut r = Lcg(seed);
        (0..n)
            .map(|_| AgentObservation {
                position_m: [r.next() * side_m, r.next() * side_m, 1.0],
                velocity_mps: [r.next() - 0.5, r.next() - 0.5, 0.0],
                ..Default::default()
            })
            .collect()
    }

    /// The indices an all-pairs search finds within `r_m` of agent `i` (itself included):
    /// the definition, with the root.
    fn oracle(agents: &[AgentObservation], i: usize, r_m: f64) -> Vec<u32> {
        let p = agents[i].position_m;
        (0..agents.len() as u32)
            .filter(|&j| {
                let q = agents[j as usize].position_m;
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                (dx * dx + dy * dy).sqrt() < r_m
            })
            .collect()
    }

    /// Every kernel the CPU offers sums exactly the all-pairs oracle's neighbours, and gives
    /// the scalar path's sums bit for bit, on dense, sparse, clustered and degenerate swarms.
    #[test]
    fn kernels_sum_the_all_pairs_sets_bit_for_bit() {
        let mut cases: Vec<(Vec<AgentObservation>, f64)> = vec![
            (swarm(300, 10.0, 1), 1.0),
            (swarm(300, 30.0, 2), 1.0),
            (swarm(257, 10.0, 3), 2.5),
            (swarm(64, 3.0, 4), 0.3),
            (swarm(40, 10.0, 5), 1.0e4),
            (swarm(33, 10.0, 6), 0.0),
            (swarm(1, 10.0, 7), 1.0),
            (Vec::new(), 1.0),
        ];
        // Points on a lattice of spacing exactly r (ties at the bound), far from the origin.
        let lattice: Vec<AgentObservation> = (0..100)
            .map(|k| AgentObservation {
                position_m: [1e6 + (k % 10) as f64, -3e5 + (k / 10) as f64, 0.0],
                velocity_mps: [k as f64 * 0.01, 0.1, 0.0],
                ..Default::default()
            })
            .collect();
        cases.push((lattice, 1.0));
        // Non-finite and far-out positions among ordinary ones.
        let mut odd = swarm(50, 10.0, 8);
        odd[3].position_m[0] = f64::NAN;
        odd[7].position_m[1] = f64::INFINITY;
        odd[11].position_m = [1e300, -1e300, 0.0];
        odd[12].position_m = odd[13].position_m;
        cases.push((odd, 1.5));
        for (agents, r_m) in &cases {
            let n = agents.len();
            let mut cells = Cells::with_capacity(n.max(1));
            cells.rebuild(agents, *r_m, Simd::SCALAR);
            let b = squared_bound(*r_m);
            let mut sets = vec![Vec::new(); n];
            kernel::kept(&cells, b, &mut sets);
            for (i, set) in sets.iter_mut().enumerate() {
                set.sort_unstable();
                assert_eq!(*set, oracle(agents, i, *r_m), "n {n} r {r_m} agent {i}");
            }
            let mut want = (vec![0.0; n], vec![0.0; n]);
            let mut scratch = kernel::Scratch::with_capacity(n);
            kernel::velocity_sums(
                Simd::SCALAR,
                &cells,
                b,
                &mut scratch,
                &mut want.0,
                &mut want.1,
            );
            for k in Simd::available() {
                let mut cells = Cells::with_capacity(n.max(1));
                cells.rebuild(agents, *r_m, k);
                let mut got = (vec![1.0; n], vec![1.0; n]);
                kernel::velocity_sums(k, &cells, b, &mut scratch, &mut got.0, &mut got.1);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got.0), bits(&want.0), "{k:?} n {n} r {r_m}");
                assert_eq!(bits(&got.1), bits(&want.1), "{k:?} n {n} r {r_m}");
            }
        }
    }

    /// Every kernel the CPU offers gives the same commands, bit for bit, over 300 steps of a
    /// drifting swarm that wraps around a periodic 10 m box, with and without noise.
    #[test]
    fn every_kernel_gives_identical_commands_while_the_swarm_wraps() {
        let kernels: Vec<Simd> = Simd::available().collect();
        for eta in [0.0, 0.5] {
            let n = 300;
            let mut values = Params::default_values();
            values[2] = eta;
            let capacity = Capacity {
                max_agents: n,
                max_shills: 0,
            };
            let mut runs: Vec<_> = kernels
                .iter()
                .map(|&k| {
                    let mut p = Vicsek1995::create(&values, capacity).unwrap();
                    p.set_kernel(k);
                    (p, swarm(n, 10.0, 11), Lcg(5))
                })
                .collect();
            let env = Env {
                arena: ArenaView {
                    min_m: [0.0; 3],
                    max_m: [10.0, 10.0, 2.0],
                    walled_axes: 7,
                    periodic_axes: 3,
                },
                shills: &[],
                obstacles: &[],
                faces: &[],
                terrain: None,
            };
            let mut first = vec![UpperCommand::default(); n];
            let mut out = vec![UpperCommand::default(); n];
            for step in 0..300 {
                for (r, (plugin, agents, stream)) in runs.iter_mut().enumerate() {
                    let input = Input {
                        time_s: step as f64 * 0.1,
                        dt_s: 0.1,
                        agents,
                        own: &[],
                        heard: None,
                        env,
                        lidar: None,
                    };
                    let mut random = RandomSource::lend(stream);
                    plugin.step(&input, &mut random, &mut out).unwrap();
                    if r == 0 {
                        first.copy_from_slice(&out);
                    } else {
                        for (i, (a, b)) in out.iter().zip(&first).enumerate() {
                            assert_eq!(
                                a.rows().map(f64::to_bits),
                                b.rows().map(f64::to_bits),
                                "{:?} step {step} agent {i}",
                                kernels[r]
                            );
                        }
                    }
                    // Fly 0.5 m/s along the command (wrapping at the box edges).
                    for (a, c) in agents.iter_mut().zip(&out) {
                        a.velocity_mps = c.velocity_mps;
                        for k in 0..2 {
                            a.position_m[k] =
                                (a.position_m[k] + 5.0 * c.velocity_mps[k] * 0.1).rem_euclid(10.0);
                        }
                    }
                }
            }
        }
    }
}
