//! VirtualFleet without sockets: flights with the point-mass and quadcopter models, failsafes,
//! emergency, bad input.

use coflyers_bridge_sim::{DronePhase, SimBridgeError, VirtualFleet, VirtualFleetConfig};
use coflyers_sim::scenario::{Scenario, load_str};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};

const MS: u64 = 1_000_000;
const TICK_NS: u64 = 10 * MS;

/// Three agents at (1, 2, 1), (3, 2, 1), (5, 2, 1).
fn scenario(model: &str) -> Scenario {
    let text = format!(
        r#"
name = "fleet-test"
number = 3
time_max = 10
sample_time_motion = 0.0025
sample_time_control_upper = 0.1
sample_time_control_bottom = 0.0025
motion_model_type = "{model}"
swarm_algorithm_type = "vasarhelyi"
evaluation_metric_type = "evaluation_0"
[initial]
kind = "explicit"
positions_m = [[1.0, 2.0, 1.0], [3.0, 2.0, 1.0], [5.0, 2.0, 1.0]]
"#
    );
    load_str(&text, None, &[]).unwrap()
}

fn command(drone: u32, kind: CommandKind, values: &[f64]) -> DroneCommand {
    let mut c = DroneCommand {
        drone,
        kind,
        ..DroneCommand::default()
    };
    c.values[..values.len()].copy_from_slice(values);
    c
}

/// A fleet plus its clock, ticking at 100 Hz like the bridge's loop.
struct Rig {
    fleet: VirtualFleet,
    now_ns: u64,
    states: [DroneState; 3],
}

impl Rig {
    fn new(model: &str, drones: &[u32], configure: impl FnOnce(&mut VirtualFleetConfig)) -> Self {
        let mut config = VirtualFleetConfig::new(drones.to_vec());
        configure(&mut config);
        let now_ns = 1_000_000_000;
        Self {
            fleet: VirtualFleet::new(&scenario(model), &config, now_ns).unwrap(),
            now_ns,
            states: [DroneState::default(); 3],
        }
    }

    /// Runs `seconds`, sending `cmd` (if any) every tick.
    fn run(&mut self, seconds: f64, cmd: Option<&DroneCommand>) {
        let ticks = (seconds * 100.0).round() as u64;
        for _ in 0..ticks {
            if let Some(c) = cmd {
                self.fleet.apply(c);
            }
            self.now_ns += TICK_NS;
            self.fleet.advance(self.now_ns);
        }
    }

    fn state(&mut self, drone: u32) -> DroneState {
        let n = self.fleet.states(&mut self.states, self.now_ns);
        *self.states[..n]
            .iter()
            .find(|s| s.drone == drone)
            .expect("the fleet serves the drone")
    }
}

fn near(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn takeoff_velocity_hover_land(model: &str) {
    // The quadcopter's PID cascade (the original's gains) overshoots and settles slowly.
    let (tol, settle_s) = if model == "quadcopter" {
        (0.08, 25.0)
    } else {
        (0.03, 15.0)
    };
    let mut r = Rig::new(model, &[0, 2], |_| {});
    let s = r.state(0);
    assert_eq!(
        s.position_m,
        [1.0, 2.0, 0.0],
        "starts on the ground below agent 0"
    );
    assert_eq!(s.flags & DroneState::FLAG_FLYING, 0);
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed));

    // TAKEOFF to 1.2 m at the current xy.
    r.run(settle_s, Some(&command(0, CommandKind::TAKEOFF, &[1.2])));
    let s = r.state(0);
    assert_ne!(s.flags & DroneState::FLAG_FLYING, 0);
    assert!(
        near(s.position_m[2], 1.2, tol),
        "{model}: takeoff height {s:?}"
    );
    assert!(
        near(s.position_m[0], 1.0, tol) && near(s.position_m[1], 2.0, tol),
        "{s:?}"
    );

    // VELOCITY_HORIZONTAL 0.4 m/s along x at 1.2 m, then 3-D VELOCITY along -y.
    r.run(
        4.0,
        Some(&command(
            0,
            CommandKind::VELOCITY_HORIZONTAL,
            &[0.4, 0.0, 1.2, 0.0],
        )),
    );
    let s = r.state(0);
    assert!(near(s.velocity_mps[0], 0.4, 0.05), "{model}: {s:?}");
    assert!(s.position_m[0] > 1.8, "{model}: moved along x: {s:?}");
    assert!(
        near(s.position_m[2], 1.2, 0.1),
        "{model}: height held: {s:?}"
    );
    r.run(
        3.0,
        Some(&command(0, CommandKind::VELOCITY, &[0.0, -0.3, 0.0, 0.0])),
    );
    let s = r.state(0);
    assert!(near(s.velocity_mps[1], -0.3, 0.05), "{model}: {s:?}");
    assert!(near(s.velocity_mps[0], 0.0, 0.05), "{model}: {s:?}");

    // HOVER: holds the position latched when it began (the drone stops and comes back).
    r.fleet.apply(&command(0, CommandKind::HOVER, &[0.0]));
    let latched = r.state(0).position_m;
    r.run(settle_s, Some(&command(0, CommandKind::HOVER, &[0.0])));
    let s = r.state(0);
    for k in 0..3 {
        assert!(
            near(s.position_m[k], latched[k], tol),
            "{model}: hover {s:?} vs {latched:?}"
        );
    }
    assert!(
        s.velocity_mps.iter().all(|v| v.abs() < 0.05),
        "{model}: {s:?}"
    );

    // POSITION.
    r.run(
        settle_s,
        Some(&command(0, CommandKind::POSITION, &[2.0, 3.0, 1.5, 0.0])),
    );
    let s = r.state(0);
    for (k, want) in [2.0, 3.0, 1.5].into_iter().enumerate() {
        assert!(near(s.position_m[k], want, tol), "{model}: position {s:?}");
    }

    // LAND to the ground: landed, motors off, still.
    r.run(15.0, Some(&command(0, CommandKind::LAND, &[0.0])));
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed), "{model}");
    let s = r.state(0);
    assert_eq!(s.flags & DroneState::FLAG_FLYING, 0);
    assert_eq!(s.position_m[2], 0.0);
    assert!(
        near(s.position_m[0], 2.0, tol) && near(s.position_m[1], 3.0, tol),
        "{s:?}"
    );
    assert_eq!(s.velocity_mps, [0.0; 3]);
    r.run(2.0, Some(&command(0, CommandKind::LAND, &[0.0])));
    assert_eq!(
        r.state(0).position_m,
        s.position_m,
        "a landed drone stays still"
    );
    let c = r.fleet.counters();
    assert_eq!((c.takeoffs, c.landings, c.touchdowns), (1, 1, 0), "{c:?}");

    // The other drone was never commanded: still on the ground where it started.
    let other = r.state(2);
    assert_eq!(other.position_m, [5.0, 2.0, 0.0]);
    assert_eq!(other.flags, 0);
    assert!(
        other.battery_frac > 0.99 && other.battery_frac < 1.0,
        "drains slowly: {other:?}"
    );
    assert!(s.battery_frac < other.battery_frac, "flight drains faster");
}

#[test]
fn point_mass_takeoff_velocity_hover_land() {
    takeoff_velocity_hover_land("point_mass");
}

#[test]
fn quadcopter_takeoff_velocity_hover_land() {
    takeoff_velocity_hover_land("quadcopter");
}

#[test]
fn emergency_drops_the_drone_which_stays_on_the_ground() {
    for model in ["point_mass", "quadcopter"] {
        let mut r = Rig::new(model, &[0, 1, 2], |_| {});
        r.run(25.0, Some(&command(2, CommandKind::TAKEOFF, &[1.5])));
        let before = r.state(2);
        assert!(near(before.position_m[2], 1.5, 0.08), "{model}: {before:?}");
        r.fleet.apply(&command(2, CommandKind::EMERGENCY, &[]));
        assert_eq!(r.fleet.phase(2), Some(DronePhase::Falling));
        r.run(0.2, None);
        let s = r.state(2);
        assert_eq!(s.flags & DroneState::FLAG_FLYING, 0, "motors off");
        // Free fall: z = 1.5 - g t²/2 at t = 0.2 s (Euler at 2.5 ms).
        assert!(
            near(s.position_m[2], 1.5 - 0.5 * 9.81 * 0.04, 0.02),
            "{model}: {s:?}"
        );
        assert!(near(s.velocity_mps[2], -9.81 * 0.2, 0.05), "{model}: {s:?}");
        r.run(1.0, None);
        assert_eq!(r.fleet.phase(2), Some(DronePhase::Landed));
        let down = r.state(2);
        assert_eq!(down.position_m[2], 0.0);
        assert!(
            near(down.position_m[0], before.position_m[0], 0.05),
            "{down:?}"
        );
        // It stays there: flight commands are ignored, only TAKEOFF lifts it again.
        r.run(
            3.0,
            Some(&command(2, CommandKind::POSITION, &[4.0, 4.0, 1.0, 0.0])),
        );
        assert_eq!(r.state(2).position_m, down.position_m);
        let c = r.fleet.counters();
        assert_eq!(c.emergencies, 1);
        assert_eq!(c.ignored, 300, "{c:?}");
        r.run(25.0, Some(&command(2, CommandKind::TAKEOFF, &[1.0])));
        let s = r.state(2);
        assert!(
            near(s.position_m[2], 1.0, 0.08),
            "{model}: takes off again: {s:?}"
        );
    }
}

#[test]
fn bad_commands_are_ignored_and_counted() {
    let mut r = Rig::new("point_mass", &[0, 1], |_| {});
    r.fleet.apply(&command(7, CommandKind::TAKEOFF, &[1.0]));
    r.fleet.apply(&command(2, CommandKind::TAKEOFF, &[1.0]));
    r.fleet
        .apply(&command(0, CommandKind::TAKEOFF, &[f64::NAN]));
    r.fleet.apply(&command(0, CommandKind(99), &[1.0]));
    r.run(1.0, None);
    let c = r.fleet.counters();
    assert_eq!((c.unknown_drone, c.invalid, c.commands), (2, 2, 0), "{c:?}");
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed));
    // Flight commands for a landed drone are ignored (counted); NONE, ARM, HOVER, LAND are not.
    for kind in [
        CommandKind::NONE,
        CommandKind::ARM,
        CommandKind::HOVER,
        CommandKind::LAND,
    ] {
        r.fleet.apply(&command(0, kind, &[0.0]));
    }
    r.fleet
        .apply(&command(0, CommandKind::VELOCITY, &[1.0, 0.0, 0.0, 0.0]));
    r.fleet.apply(&command(0, CommandKind::TAKEOFF, &[0.0]));
    r.run(1.0, None);
    let c = r.fleet.counters();
    assert_eq!((c.commands, c.ignored, c.takeoffs), (6, 2, 0), "{c:?}");
    assert_eq!(r.state(0).position_m, [1.0, 2.0, 0.0]);
}

#[test]
fn attitude_and_full_state_hover_and_are_counted() {
    let mut r = Rig::new("point_mass", &[1], |_| {});
    r.run(10.0, Some(&command(1, CommandKind::TAKEOFF, &[1.0])));
    r.run(
        2.0,
        Some(&command(1, CommandKind::VELOCITY, &[0.5, 0.0, 0.0, 0.0])),
    );
    r.fleet
        .apply(&command(1, CommandKind::ATTITUDE, &[0.0, 0.2, 0.2, 0.5]));
    let latched = r.state(1).position_m;
    let mut full = [0.0; 16];
    full[0] = 9.0;
    full[9] = 1.0;
    r.run(10.0, Some(&command(1, CommandKind::FULL_STATE, &full)));
    let s = r.state(1);
    for k in 0..3 {
        assert!(
            near(s.position_m[k], latched[k], 0.05),
            "{s:?} vs {latched:?}"
        );
    }
    assert_eq!(r.fleet.counters().unsupported, 1001);
}

#[test]
fn airborne_start_hovers_at_the_scenario_heights() {
    let mut r = Rig::new("quadcopter", &[0, 1, 2], |c| c.airborne = true);
    for d in 0..3 {
        assert_eq!(r.fleet.phase(d), Some(DronePhase::Flying));
    }
    r.run(12.0, None);
    let s = r.state(1);
    assert_ne!(s.flags & DroneState::FLAG_FLYING, 0);
    assert!(near(s.position_m[2], 1.0, 0.05), "{s:?}");
    assert!(near(s.position_m[0], 3.0, 0.05), "{s:?}");
    assert_eq!(
        s.flags & DroneState::FLAG_FAILSAFE,
        0,
        "no commander yet: no failsafe"
    );
}

#[test]
fn descending_into_the_ground_is_a_touchdown() {
    let mut r = Rig::new("point_mass", &[0], |_| {});
    r.run(8.0, Some(&command(0, CommandKind::TAKEOFF, &[0.5])));
    r.run(
        5.0,
        Some(&command(0, CommandKind::VELOCITY, &[0.0, 0.0, -0.3, 0.0])),
    );
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed));
    assert_eq!(r.fleet.counters().touchdowns, 1);
    assert_eq!(r.state(0).position_m[2], 0.0);
}

#[test]
fn a_flat_battery_lands_the_drone_and_refuses_takeoff() {
    let mut r = Rig::new("point_mass", &[0], |c| c.battery_flight_s = 10.0);
    r.run(6.0, Some(&command(0, CommandKind::TAKEOFF, &[1.0])));
    let s = r.state(0);
    assert!(near(s.battery_frac, 0.4, 0.01), "{s:?}");
    r.run(2.5, Some(&command(0, CommandKind::HOVER, &[0.0])));
    assert_ne!(r.state(0).flags & DroneState::FLAG_BATTERY_LOW, 0);
    r.run(
        10.0,
        Some(&command(0, CommandKind::POSITION, &[1.0, 2.0, 1.0, 0.0])),
    );
    let s = r.state(0);
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed), "{s:?}");
    assert_ne!(s.flags & DroneState::FLAG_FAILSAFE, 0);
    let c = r.fleet.counters();
    assert_eq!(c.battery_lands, 1);
    r.run(1.0, Some(&command(0, CommandKind::TAKEOFF, &[1.0])));
    assert_eq!(r.fleet.phase(0), Some(DronePhase::Landed));
}

#[test]
fn time_goes_forward_in_whole_steps_and_a_long_lag_is_skipped() {
    let mut r = Rig::new("point_mass", &[0], |_| {});
    let t0 = r.fleet.time_ns();
    r.fleet.advance(t0 + 7 * MS);
    assert_eq!(r.fleet.time_ns(), t0 + 5 * MS, "two 2.5 ms steps");
    r.fleet.advance(t0 + 3 * MS);
    assert_eq!(r.fleet.time_ns(), t0 + 5 * MS, "time never goes back");
    r.fleet.advance(t0 + 10_000 * MS);
    let c = r.fleet.counters();
    assert_eq!(c.steps, 2 + 100, "at most 0.25 s is simulated: {c:?}");
    assert_eq!(c.skipped_steps, 3898, "{c:?}");
}

#[test]
fn configuration_errors_name_the_setting() {
    let s = scenario("point_mass");
    let e = VirtualFleet::new(&s, &VirtualFleetConfig::new(vec![1, 3]), 0)
        .err()
        .unwrap();
    assert!(
        matches!(e, SimBridgeError::DroneOutsideScenario { drone: 3, .. }),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("drone 3 has no agent in the scenario"),
        "{e}"
    );
    let mut c = VirtualFleetConfig::new(vec![0]);
    c.battery_flight_s = 0.0;
    let e = VirtualFleet::new(&s, &c, 0).err().unwrap();
    assert!(e.to_string().starts_with("battery_flight_s: "), "{e}");
    let e = VirtualFleet::new(&s, &VirtualFleetConfig::new(vec![]), 0)
        .err()
        .unwrap();
    assert!(e.to_string().contains("no drones"), "{e}");
}
