//! `quadcopter`: rigid body with an X mixer, first-order motors, attitude PD and a cascaded
//! position/velocity PID (spec §4.3).
//!
//! The drones are stored in groups of [`LANES`] so that one pass of plain per-lane arithmetic
//! steps a whole group (SIMD). On x86-64 CPUs with AVX-512 or AVX2 the same code runs compiled
//! for that instruction set (identical results: no FMA, no reassociation, see
//! [`super::lanes`]). The last group is padded with idle drones that hold their place and are
//! never reported.

mod control;
mod dynamics;

use coflyers_abi::{AgentObservation, UpperCommand};

use super::lanes::{LANES, Wide};
use super::masks::BottomMask;
use super::params::QuadcopterParams;
use super::pid::PidClock;
use crate::math::V3;
use coflyers_fastmath::{Level, Simd};
use control::{ControlInput, ControlMemory, Controller};
use dynamics::{Body, Plant};

/// Rows of the quadcopter state.
pub const STATE_ROWS: usize = 17;

/// One lane group of drones.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Group {
    body: Body,
    /// Bottom commands [yaw rate rad/s, roll rad, pitch rad, thrust N].
    cmd: [Wide; 4],
    mem: ControlMemory,
}

/// A swarm of quadcopters.
#[derive(Clone, Debug)]
pub struct QuadcopterSwarm {
    controller: Controller,
    plant: Plant,
    groups: Vec<Group>,
    /// Per drone (padding included): position (m) and yaw (rad) held while the mode is
    /// unknown, latched when such a mode begins.
    holds: Vec<Option<[f64; 4]>>,
    n: usize,
    /// Controller inputs per group, rebuilt only when the commands change (they are held for
    /// many bottom periods between upper updates).
    inputs: Vec<ControlInput>,
    /// The commands `inputs` were built from (valid once `inputs_built`).
    inputs_from: Vec<UpperCommand>,
    inputs_built: bool,
    /// Which build of the lane code runs.
    kernel: Simd,
}

impl QuadcopterSwarm {
    /// Drones at the given positions (m) and velocities (m/s), level (identity quaternion),
    /// zero body rates, motors stopped, zero bottom command.
    pub fn new(p: &QuadcopterParams, positions_m: &[V3], velocities_mps: &[V3]) -> Self {
        assert_eq!(
            positions_m.len(),
            velocities_mps.len(),
            "one velocity per position"
        );
        let n = positions_m.len();
        let groups = (0..n.div_ceil(LANES))
            .map(|g| {
                let mut s = [Wide::ZERO; STATE_ROWS];
                s[6] = Wide::ONE;
                for l in 0..LANES {
                    if let (Some(x), Some(v)) = (
                        positions_m.get(g * LANES + l),
                        velocities_mps.get(g * LANES + l),
                    ) {
                        for k in 0..3 {
                            s[k].0[l] = x[k];
                            s[3 + k].0[l] = v[k];
                        }
                    }
                }
                Group {
                    body: Body::new(s),
                    cmd: [Wide::ZERO; 4],
                    mem: ControlMemory::default(),
                }
            })
            .collect::<Vec<_>>();
        let holds = vec![None; groups.len() * LANES];
        let inputs = vec![ControlInput::default(); groups.len()];
        Self {
            controller: Controller::new(p),
            plant: Plant::new(p),
            groups,
            holds,
            n,
            inputs,
            inputs_from: vec![UpperCommand::default(); n],
            inputs_built: false,
            kernel: Simd::detect(),
        }
    }

    /// Number of drones.
    pub fn n_agents(&self) -> usize {
        self.n
    }

    #[inline]
    fn lane(i: usize) -> (usize, usize) {
        (i / LANES, i % LANES)
    }

    /// Writes position, velocity, acceleration (last dstates) and ZXY attitude [yaw, roll, pitch].
    pub fn observe(&self, out: &mut [AgentObservation]) {
        assert_eq!(out.len(), self.n, "one observation slot per agent");
        for (i, o) in out.iter_mut().enumerate() {
            let (g, l) = Self::lane(i);
            let b = &self.groups[g].body;
            o.position_m = [b.s[0].0[l], b.s[1].0[l], b.s[2].0[l]];
            o.velocity_mps = [b.s[3].0[l], b.s[4].0[l], b.s[5].0[l]];
            o.acceleration_mps2 = [b.acc[0].0[l], b.acc[1].0[l], b.acc[2].0[l]];
            o.attitude_rad = [
                b.att.yaw_rad.0[l],
                b.att.roll_rad.0[l],
                b.att.pitch_rad.0[l],
            ];
        }
    }

    /// `qm_control` for every drone with PID time step `period_s` (the bottom period, s);
    /// `reset` starts the PID memories afresh (the original's t = 0 call).
    ///
    /// An unknown mode (not 2..=8; the original would fail on it) holds the drone at the
    /// position and yaw it had when the unknown mode began, like HOVER there with no
    /// feed-forward.
    pub fn bottom_control(&mut self, reset: bool, commands: &[UpperCommand], period_s: f64) {
        assert_eq!(commands.len(), self.n, "one command per agent");
        if !(self.inputs_built && same_bits(&self.inputs_from, commands)) {
            self.build_inputs(commands);
        }
        let clock = PidClock::new(period_s);
        let ctl = &self.controller;
        for (grp, inp) in self.groups.iter_mut().zip(&self.inputs) {
            match self.kernel.level() {
                Level::Scalar => control_group(ctl, grp, reset, &clock, inp),
                // SAFETY: a `Simd` is only made for a level the CPU supports.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { control_group_avx2(ctl, grp, reset, &clock, inp) },
                #[cfg(target_arch = "x86_64")]
                Level::Avx512 => unsafe { control_group_avx512(ctl, grp, reset, &clock, inp) },
            }
        }
    }

    /// Rebuilds the controller inputs from `commands` (and latches the holds of drones whose
    /// mode is unknown).
    fn build_inputs(&mut self, commands: &[UpperCommand]) {
        let lanes = self.holds.chunks_exact_mut(LANES);
        for (g, ((grp, inp), holds)) in self
            .groups
            .iter()
            .zip(&mut self.inputs)
            .zip(lanes)
            .enumerate()
        {
            let body = &grp.body;
            for (l, hold) in holds.iter_mut().enumerate() {
                let c = commands.get(g * LANES + l);
                match c.and_then(|c| BottomMask::for_mode(c.mode, true).map(|m| (m, c))) {
                    Some((m, c)) => {
                        *hold = None;
                        inp.set_lane(l, m, c);
                    }
                    None => {
                        let (s, yaw) = (&body.s, body.att.yaw_rad.0[l]);
                        let h = *hold.get_or_insert([s[0].0[l], s[1].0[l], s[2].0[l], yaw]);
                        let c = UpperCommand {
                            position_m: [h[0], h[1], h[2]],
                            yaw_rad: h[3],
                            ..UpperCommand::default()
                        };
                        inp.set_lane(l, BottomMask::POSITION, &c);
                    }
                }
            }
        }
        self.inputs_from.copy_from_slice(commands);
        self.inputs_built = true;
    }

    /// One motion step of `dt_s` for every drone under its stored bottom command.
    pub fn step(&mut self, dt_s: f64) {
        let plant = &self.plant;
        for g in &mut self.groups {
            match self.kernel.level() {
                Level::Scalar => step_group(plant, g, dt_s),
                // SAFETY: a `Simd` is only made for a level the CPU supports.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { step_group_avx2(plant, g, dt_s) },
                #[cfg(target_arch = "x86_64")]
                Level::Avx512 => unsafe { step_group_avx512(plant, g, dt_s) },
            }
        }
    }

    /// Applies `f` to every drone's position (for the periodic wrap).
    pub(crate) fn for_each_position(&mut self, mut f: impl FnMut(&mut [f64; 3])) {
        for i in 0..self.n {
            let (g, l) = Self::lane(i);
            let s = &mut self.groups[g].body.s;
            let mut x = [s[0].0[l], s[1].0[l], s[2].0[l]];
            f(&mut x);
            for k in 0..3 {
                s[k].0[l] = x[k];
            }
        }
    }

    /// Applies `f` to every drone's world-frame velocity (rows 3–5; the unit model's outer
    /// noise).
    pub(crate) fn for_each_velocity(&mut self, mut f: impl FnMut(&mut [f64; 3])) {
        for i in 0..self.n {
            let (g, l) = Self::lane(i);
            let s = &mut self.groups[g].body.s;
            let mut v = [s[3].0[l], s[4].0[l], s[5].0[l]];
            f(&mut v);
            for k in 0..3 {
                s[3 + k].0[l] = v[k];
            }
        }
    }

    /// The 17 state rows of drone `i`; returns 17.
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        assert!(i < self.n, "agent {i} of {}", self.n);
        let (g, l) = Self::lane(i);
        for (o, row) in out[..STATE_ROWS].iter_mut().zip(&self.groups[g].body.s) {
            *o = row.0[l];
        }
        STATE_ROWS
    }

    /// The last bottom command [yaw rate, roll, pitch, thrust].
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        assert!(i < self.n, "agent {i} of {}", self.n);
        let (g, l) = Self::lane(i);
        self.groups[g].cmd.map(|c| c.0[l])
    }

    /// Runs another build of the lane code (tests compare them).
    #[cfg(test)]
    fn with_kernel(mut self, kernel: Simd) -> Self {
        self.kernel = kernel;
        self
    }
}

// One lane group per call, so that the loops over lanes inside each kernel are what the
// compiler vectorises (vectorising the loop over groups instead costs a shuffle per lane).

/// Declares a group kernel in the portable build and, on x86-64, in AVX2 and AVX-512 builds.
macro_rules! kernels {
    ($(#[$doc:meta])* fn $name:ident / $avx2:ident / $avx512:ident ($($arg:ident: $ty:ty),*) $body:block) => {
        $(#[$doc])*
        #[inline(never)]
        fn $name($($arg: $ty),*) $body

        /// The same, compiled for AVX2.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[inline(never)]
        unsafe fn $avx2($($arg: $ty),*) $body

        /// The same, compiled for AVX-512.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        #[inline(never)]
        unsafe fn $avx512($($arg: $ty),*) $body
    };
}

kernels! {
    /// The controller for one group.
    fn control_group / control_group_avx2 / control_group_avx512 (
        ctl: &Controller, g: &mut Group, reset: bool, clock: &PidClock, inp: &ControlInput
    ) {
        let s = &g.body.s;
        ctl.command(&mut g.mem, reset, clock, inp, &s[0..3], &s[3..6], &g.body.att, &mut g.cmd);
    }
}

kernels! {
    /// The dynamics for one group.
    fn step_group / step_group_avx2 / step_group_avx512 (plant: &Plant, g: &mut Group, dt_s: f64) {
        plant.step(&mut g.body, &g.cmd, dt_s);
    }
}

/// True if both command lists are bit-for-bit equal.
fn same_bits(a: &[UpperCommand], b: &[UpperCommand]) -> bool {
    as_bytes(a) == as_bytes(b)
}

const _: () = assert!(
    size_of::<UpperCommand>() == 2 * 4 + 12 * 8,
    "UpperCommand has no padding"
);

/// The bytes of a command list.
fn as_bytes(c: &[UpperCommand]) -> &[u8] {
    // SAFETY: `UpperCommand` is `#[repr(C)]` plain data (two u32 then twelve f64) without
    // padding (asserted above), so all `size_of_val(c)` bytes are initialised, and u8 has no
    // alignment requirement; the borrow keeps `c` alive and unchanged.
    unsafe { std::slice::from_raw_parts(c.as_ptr().cast::<u8>(), size_of_val(c)) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_abi::ControlMode;

    #[test]
    fn every_build_agrees_bit_for_bit() {
        let p = QuadcopterParams::default();
        let n = LANES + 3;
        let pos: Vec<V3> = (0..n).map(|i| [i as f64, -0.5 * i as f64, 1.0]).collect();
        let vel: Vec<V3> = (0..n).map(|i| [1e-4 * i as f64, 2e-4, 0.0]).collect();
        let cmds: Vec<UpperCommand> = (0..n as u32)
            .map(|i| UpperCommand {
                mode: ControlMode(2 + i % 8),
                position_m: [1.0, 2.0, 1.5],
                yaw_rad: 2.0 * i as f64,
                velocity_mps: [0.1, -0.2, 0.05],
                acceleration_mps2: [0.3, 0.1, -0.2],
                ..UpperCommand::default()
            })
            .collect();
        let fly = |kernel: Simd| {
            let mut m = QuadcopterSwarm::new(&p, &pos, &vel).with_kernel(kernel);
            for s in 0..3000 {
                m.bottom_control(s == 0, &cmds, 0.0025);
                m.step(0.0025);
            }
            m
        };
        let reference = fly(Simd::SCALAR);
        let mut rows = [0.0; 17];
        for i in 0..n {
            reference.state_rows(i, &mut rows);
            assert!(rows.iter().all(|x| x.is_finite()), "{rows:?}");
        }
        let kernels: Vec<Simd> = Simd::available().collect();
        eprintln!("builds compared: {kernels:?}");
        for k in kernels {
            let m = fly(k);
            // Debug prints every f64 exactly (shortest round-trip form, −0 and NaN included).
            let same = format!("{:?}", m.groups) == format!("{:?}", reference.groups);
            assert!(same, "{k:?} differs from the portable build");
        }
    }
}
