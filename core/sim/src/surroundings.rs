//! What a swarm plugin sees besides the agents — the map (arena, obstacle faces, terrain), the
//! shill agents and the lidar's scan — built in one place for both hosts: the simulator's
//! [`crate::world::World`] and the commander (`coflyers fly`) own a [`Surroundings`] each and
//! call it the same way, so a plugin gets the same [`EnvironmentView`] and [`LidarView`] for the
//! same scenario, poses and clock.
//!
//! Per upper tick a host calls [`Surroundings::scan`] with the poses the plugin is about to get
//! (the simulator: the true states; the commander: the logged poses), then [`Surroundings::views`];
//! after each motion step (simulator) or each tick (commander) it calls
//! [`Surroundings::advance`], which moves the dynamic obstacles. Nothing of it allocates.

use coflyers_abi::AgentObservation;
use coflyers_abi::env::{ArenaView, EnvironmentView, LidarView, ShillAgent};

use crate::map::{Map, MapError, generate_shills};
use crate::scenario::Scenario;
use crate::sensor::lidar::Lidar;

/// The map, the shills and the lidar of one scenario, for up to `max_agents` agents.
#[derive(Clone, Debug)]
pub struct Surroundings {
    map: Map,
    shills: Vec<ShillAgent>,
    lidar: Option<Lidar>,
}

impl Surroundings {
    /// The surroundings of `s` for `max_agents` agents: its map, its shills (when
    /// `map.shill.activate`) and its lidar (when `sensor.activate`).
    pub fn from_scenario(s: &Scenario, max_agents: usize) -> Result<Self, MapError> {
        let map = Map::from_params(&s.map)?;
        let shills = if s.map.shill.activate {
            generate_shills(&map, &s.map.shill)
        } else {
            Vec::new()
        };
        let lidar = s
            .sensor
            .activate
            .then(|| Lidar::new(&s.sensor, max_agents, &map));
        Ok(Self { map, shills, lidar })
    }

    /// Nothing: an unbounded arena, no faces, no shills, no lidar.
    pub fn empty() -> Self {
        Self::from_parts(Map::empty(), Vec::new(), None)
    }

    /// Only an arena: no faces, no shills, no lidar.
    pub fn arena_only(arena: ArenaView) -> Self {
        let mut map = Map::empty();
        map.arena = arena;
        Self {
            map,
            shills: Vec::new(),
            lidar: None,
        }
    }

    /// From built parts.
    pub fn from_parts(map: Map, shills: Vec<ShillAgent>, lidar: Option<Lidar>) -> Self {
        Self { map, shills, lidar }
    }

    /// The map.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The map, mutably (e.g. to replace faces; call [`Map::rebuild_index`] after).
    pub fn map_mut(&mut self) -> &mut Map {
        &mut self.map
    }

    /// The shill agents.
    pub fn shills(&self) -> &[ShillAgent] {
        &self.shills
    }

    /// The lidar and its last scan, if the scenario has one.
    pub fn lidar(&self) -> Option<&Lidar> {
        self.lidar.as_ref()
    }

    /// Agents the lidar has buffers for (0 without a lidar).
    pub fn lidar_agents(&self) -> usize {
        self.lidar.as_ref().map_or(0, Lidar::n_agents)
    }

    /// Moves the dynamic obstacles by one step of `dt_s` ending at `time_s` (s); see
    /// [`Map::update_dynamic`]. No allocation.
    pub fn advance(&mut self, time_s: f64, dt_s: f64) {
        self.map.update_dynamic(time_s, dt_s);
    }

    /// Scans the lidar (if any) from `agents`' positions and attitudes: agent `i`'s ranges are
    /// the `i`-th block of the view. No allocation.
    pub fn scan(&mut self, agents: &[AgentObservation]) {
        if let Some(l) = &mut self.lidar {
            l.scan(agents, &self.map);
        }
    }

    /// The views for one plugin step (valid while `self` is borrowed): the environment, and the
    /// lidar's last scan if there is a lidar.
    pub fn views(&self) -> (EnvironmentView, Option<LidarView>) {
        (
            self.map.env_view(&self.shills),
            self.lidar.as_ref().map(Lidar::view),
        )
    }
}

/// `n` elements at `p` (empty for `n = 0` or a null `p`).
///
/// # Safety
/// For `n > 0` and a non-null `p`, `p` points at `n` initialised elements that outlive `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        // SAFETY: the caller's contract.
        unsafe { std::slice::from_raw_parts(p, n) }
    }
}

/// A word-wise multiply-xorshift hash (one multiply per word, so digesting every tick costs
/// little; equality checks only, not cryptographic).
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn word(&mut self, w: u64) {
        let h = (self.0 ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = h ^ (h >> 29);
    }

    fn f(&mut self, v: f64) {
        self.word(v.to_bits());
    }

    fn v3(&mut self, v: [f64; 3]) {
        v.into_iter().for_each(|x| self.f(x));
    }
}

/// Digests of what a plugin was handed, read through the views' raw pointers as the plugin
/// reads them (so a host can log them and a test can recompute them from logged poses).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewDigest {
    /// Every obstacle's pose (position, rotation, scale, id, static flag, face range); the
    /// faces follow from the poses (and the lidar digest covers what they do to the beams).
    pub obstacles: u64,
    /// Every shill agent's position and direction.
    pub shills: u64,
    /// Every range of the first `n_agents` agents' scans, their beam angles and counts
    /// (0 without a lidar).
    pub lidar: u64,
}

impl ViewDigest {
    /// The digest of `env` and `lidar` for a step over `n_agents` agents. No allocation.
    ///
    /// # Safety
    /// The views must be valid as for a plugin step: every pointer with a non-zero count
    /// points at that many elements (`lidar.ranges_m` at `n_agents · n_azimuth · n_elevation`).
    pub unsafe fn of(env: &EnvironmentView, lidar: Option<&LidarView>, n_agents: usize) -> Self {
        let mut h = Fnv::new();
        let obstacles: &[coflyers_abi::ObstacleView] =
            unsafe { slice(env.obstacles, env.n_obstacles as usize) };
        for o in obstacles {
            h.word(o.id as u64);
            h.word(u64::from(o.is_static));
            h.word(u64::from(o.first_face) << 32 | u64::from(o.face_count));
            h.v3(o.position_m);
            h.v3(o.rotation_rad);
            h.v3(o.scale);
        }
        let obstacles = h.0;
        let mut h = Fnv::new();
        let shills: &[ShillAgent] = unsafe { slice(env.shills, env.n_shills as usize) };
        for s in shills {
            h.v3(s.position_m);
            h.v3(s.direction);
        }
        let shills = h.0;
        let lidar = lidar.map_or(0, |l| {
            let (na, ne) = (l.n_azimuth as usize, l.n_elevation as usize);
            let mut h = Fnv::new();
            h.word((na as u64) << 32 | ne as u64);
            let az: &[f64] = unsafe { slice(l.azimuth_rad, na) };
            let el: &[f64] = unsafe { slice(l.elevation_rad, ne) };
            let ranges: &[f64] = unsafe { slice(l.ranges_m, n_agents * na * ne) };
            az.iter().chain(el).chain(ranges).for_each(|&v| h.f(v));
            h.0
        });
        Self {
            obstacles,
            shills,
            lidar,
        }
    }
}
