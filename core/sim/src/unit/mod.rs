//! robotsim's realistic unit model as a layer between the true states and what a swarm
//! algorithm (or a commander, through `bridges/sim`) receives; works with every motion model
//! and every plugin.
//!
//! At every tick (the upper-control period in the simulator) [`UnitModel::observe`] stores the
//! truth in a delay ring. Every `t_GPS` it refreshes:
//! 1. both GPS errors of every agent advance ([`gps`]): its own, and the separate one its
//!    neighbours receive with its packets;
//! 2. what agent `j` broadcasts becomes its state `t_del` ago plus its broadcast error
//!    ([`UnitModel::broadcast`]); what `i` knows of itself, its current state plus its own
//!    error ([`UnitModel::own`]);
//! 3. whom each agent hears is drawn from the current true positions ([`links`]).
//!
//! Between refreshes everything is held, and the simulator does not call the plugin: its
//! target is held too. The vehicle's own controller works from the measured state, so the
//! commands are shifted by the own error ([`UnitModel::correct_commands`]); outer noise is added
//! to the true velocity every motion step ([`UnitModel::perturb_velocity`]).
//!
//! Random draws come from three streams of their own, derived from the scenario seed (GPS,
//! loss, outer noise), so switching the model off leaves every other draw where it was, and one
//! effect on or off does not shift another's draws. Every buffer is sized at construction.

pub mod gps;
pub mod links;
pub mod ring;

use coflyers_abi::host::Views;
use coflyers_abi::{AgentObservation, UpperCommand};

use crate::math::V3;
use crate::rng::SimRng;
use crate::scenario::{RngKind, UnitParams, whole_ticks};
use gps::{GpsError, GpsStep};
use links::Links;
use ring::DelayRing;

/// Seed offsets of the unit model's streams ("UNIT" and a stream number).
const STREAM_GPS: u64 = 0x554e_4954_0000_0001;
const STREAM_LOSS: u64 = 0x554e_4954_0000_0002;
const STREAM_OUTER: u64 = 0x554e_4954_0000_0003;

/// Why a unit model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum UnitError {
    #[error("unit.{key}: {period_s} s is not a whole number of ticks of {tick_s} s")]
    NotWhole {
        key: &'static str,
        period_s: f64,
        tick_s: f64,
    },
}

/// The realistic unit model of `n` agents.
pub struct UnitModel {
    ring: DelayRing,
    refresh_ticks: u64,
    ticks: u64,
    gps: GpsStep,
    own_error: Vec<GpsError>,
    shared_error: Vec<GpsError>,
    own: Vec<AgentObservation>,
    broadcast: Vec<AgentObservation>,
    links: Links,
    outer_sd_per_sqrt_s: V3,
    rng_gps: SimRng,
    rng_loss: SimRng,
    rng_outer: SimRng,
}

impl UnitModel {
    /// A model ticking every `tick_s` (both `t_del` and `t_GPS` must be whole multiples),
    /// seeded from `seed`, with the delay ring filled with `initial`.
    pub fn new(
        p: &UnitParams,
        tick_s: f64,
        seed: u64,
        initial: &[AgentObservation],
    ) -> Result<Self, UnitError> {
        let ticks = |key, period_s| {
            whole_ticks(period_s, tick_s).ok_or(UnitError::NotWhole {
                key,
                period_s,
                tick_s,
            })
        };
        let delay = ticks("t_del_s", p.t_del_s)?;
        let refresh = ticks("t_gps_s", p.t_gps_s)?.max(1);
        let n = initial.len();
        let outer = |s: f64| (2.0 * s).sqrt();
        Ok(Self {
            ring: DelayRing::new(initial, delay),
            refresh_ticks: refresh as u64,
            ticks: 0,
            gps: GpsStep::new(p.sigma_gps_xy, p.sigma_gps_z, p.t_gps_s),
            own_error: vec![GpsError::default(); n],
            shared_error: vec![GpsError::default(); n],
            own: initial.to_vec(),
            broadcast: initial.to_vec(),
            links: Links::new(n, p.r_c_m, p.packet_loss_ratio, p.packet_loss_distance_m),
            outer_sd_per_sqrt_s: [
                outer(p.sigma_outer_xy),
                outer(p.sigma_outer_xy),
                outer(p.sigma_outer_z),
            ],
            rng_gps: SimRng::new(RngKind::Fast, seed ^ STREAM_GPS),
            rng_loss: SimRng::new(RngKind::Fast, seed ^ STREAM_LOSS),
            rng_outer: SimRng::new(RngKind::Fast, seed ^ STREAM_OUTER),
        })
    }

    /// Takes the truth of the current tick; returns true at a refresh (every `t_GPS`, the
    /// first tick included), when the views were rebuilt. Allocation-free.
    ///
    /// # Panics
    /// If `truth` does not hold one row per agent.
    pub fn observe(&mut self, truth: &[AgentObservation]) -> bool {
        assert_eq!(truth.len(), self.own.len(), "one truth row per agent");
        self.ring.push(truth);
        let refresh = self.ticks.is_multiple_of(self.refresh_ticks);
        self.ticks += 1;
        if refresh {
            self.refresh(truth);
        }
        refresh
    }

    /// The steps of a refresh, in robotsim's order.
    fn refresh(&mut self, truth: &[AgentObservation]) {
        if !self.gps.is_silent() {
            for e in self
                .own_error
                .iter_mut()
                .chain(self.shared_error.iter_mut())
            {
                self.gps.advance(e, &mut self.rng_gps);
            }
        }
        for ((o, t), e) in self.own.iter_mut().zip(truth).zip(&self.own_error) {
            *o = with_error(t, e);
        }
        let delayed = self.ring.delayed();
        for ((b, d), e) in self
            .broadcast
            .iter_mut()
            .zip(delayed)
            .zip(&self.shared_error)
        {
            *b = with_error(d, e);
        }
        self.links.rebuild(truth, &mut self.rng_loss);
    }

    /// What the others receive of each agent: its state `t_del` before the last refresh plus
    /// its broadcast GPS error. This is also what a virtual fleet should report.
    pub fn broadcast(&self) -> &[AgentObservation] {
        &self.broadcast
    }

    /// What each agent measures of itself at the last refresh: its state then plus its own
    /// GPS error.
    pub fn own(&self) -> &[AgentObservation] {
        &self.own
    }

    /// The agents observer `i` heard at the last refresh (ascending).
    pub fn heard(&self, i: usize) -> &[u32] {
        self.links.of(i)
    }

    /// The per-observer part of a plugin's input.
    pub fn views(&self) -> Views<'_> {
        Views {
            own: &self.own,
            heard_offsets: self.links.offsets(),
            heard: self.links.ids(),
        }
    }

    /// The own GPS errors in force.
    pub fn own_errors(&self) -> &[GpsError] {
        &self.own_error
    }

    /// The broadcast GPS errors in force.
    pub fn shared_errors(&self) -> &[GpsError] {
        &self.shared_error
    }

    /// The vehicle's controller tracks the command with its measured state: shifts every
    /// command's position and velocity rows by minus the agent's own GPS error.
    pub fn correct_commands(&self, commands: &mut [UpperCommand]) {
        for (c, e) in commands.iter_mut().zip(&self.own_error) {
            for k in 0..3 {
                c.position_m[k] -= e.position_m[k];
                c.velocity_mps[k] -= e.velocity_mps[k];
            }
        }
    }

    /// Outer noise of one agent for one motion step of `dt_s`: N(0, 2σ·dt) on each velocity
    /// component. Call once per agent, in agent order, every motion step.
    #[inline]
    pub fn perturb_velocity(&mut self, dt_s: f64, velocity_mps: &mut V3) {
        let root_dt = dt_s.sqrt();
        for (k, v) in velocity_mps.iter_mut().enumerate() {
            let sd = self.outer_sd_per_sqrt_s[k];
            if sd != 0.0 {
                *v += sd * root_dt * self.rng_outer.normal();
            }
        }
    }

    /// True if [`UnitModel::perturb_velocity`] can change anything.
    pub fn has_outer_noise(&self) -> bool {
        self.outer_sd_per_sqrt_s != [0.0; 3]
    }

    /// One call for a virtual fleet (`bridges/sim`): takes the truth of the current tick and
    /// returns what the fleet reports, the broadcast states (delayed, GPS-degraded, refreshed
    /// every `t_GPS` and held in between).
    pub fn report(&mut self, truth: &[AgentObservation]) -> &[AgentObservation] {
        self.observe(truth);
        &self.broadcast
    }
}

/// `t` with the error added to its position and velocity.
fn with_error(t: &AgentObservation, e: &GpsError) -> AgentObservation {
    let mut o = *t;
    for k in 0..3 {
        o.position_m[k] += e.position_m[k];
        o.velocity_mps[k] += e.velocity_mps[k];
    }
    o
}
