//! robotsim's realistic unit model, each effect measured against its definition: the observed
//! delay is exactly t_del (neighbour set from the current positions), everything is held for
//! exactly t_GPS, the GPS error and outer noise variances follow their formulas, the loss
//! frequency follows ratio · (d / d_loss)²; and the shipped robotsim scenario flies.

use coflyers_abi::AgentObservation;
use coflyers_sim::scenario::UnitParams;
use coflyers_sim::unit::UnitModel;

fn agents(n: usize, x: impl Fn(usize) -> f64) -> Vec<AgentObservation> {
    (0..n)
        .map(|i| AgentObservation {
            id: i as u32,
            position_m: [x(i), 0.0, 0.0],
            velocity_mps: [i as f64, 0.0, 0.0],
            ..Default::default()
        })
        .collect()
}

fn quiet() -> UnitParams {
    UnitParams {
        activate: true,
        sigma_gps_xy: 0.0,
        sigma_outer_xy: 0.0,
        ..UnitParams::default()
    }
}

mod delay_and_hold {
    use super::*;

    #[test]
    fn neighbours_are_seen_exactly_t_del_late_and_held_for_t_gps() {
        // Tick 0.1 s, t_del = 1 s (10 ticks), t_GPS = 0.3 s (3 ticks). Agent j at tick m sits at
        // x = 1000 j + m, so every observed x names the tick it was taken at.
        let p = UnitParams {
            t_del_s: 1.0,
            t_gps_s: 0.3,
            r_c_m: 1e6,
            ..quiet()
        };
        let frame = |m: usize| agents(3, |j| 1000.0 * j as f64 + m as f64);
        let mut u = UnitModel::new(&p, 0.1, 7, &frame(0)).unwrap();
        let mut refreshes = Vec::new();
        let mut last_refresh = 0;
        for m in 0..40 {
            let refreshed = u.observe(&frame(m));
            if refreshed {
                refreshes.push(m);
                last_refresh = m;
            }
            for j in 0..3 {
                let seen = u.broadcast()[j].position_m[0] - 1000.0 * j as f64;
                // The state of t_del before the last refresh (the start state before t = 0).
                assert_eq!(
                    seen,
                    last_refresh.saturating_sub(10) as f64,
                    "tick {m}, agent {j}"
                );
                let own = u.own()[j].position_m[0] - 1000.0 * j as f64;
                assert_eq!(own, last_refresh as f64, "tick {m}, own {j}");
            }
        }
        assert_eq!(refreshes, (0..40).step_by(3).collect::<Vec<_>>());
    }

    #[test]
    fn the_neighbour_set_follows_the_current_positions() {
        // Agent 1 jumps from 50 m to 5 m away at tick 20; with R_C = 10 m agent 0 hears it from
        // the first refresh after the jump, while its received position is still the old one.
        let p = UnitParams {
            t_del_s: 1.0,
            t_gps_s: 0.1,
            r_c_m: 10.0,
            ..quiet()
        };
        let frame = |m: usize| {
            agents(2, |j| {
                if j == 1 && m < 20 {
                    50.0
                } else {
                    5.0 * j as f64
                }
            })
        };
        let mut u = UnitModel::new(&p, 0.1, 7, &frame(0)).unwrap();
        for m in 0..35 {
            u.observe(&frame(m));
            let hears = u.heard(0).contains(&1);
            assert_eq!(hears, m >= 20, "tick {m}");
            let received = u.broadcast()[1].position_m[0];
            assert_eq!(received, if m < 30 { 50.0 } else { 5.0 }, "tick {m}");
        }
    }

    #[test]
    fn periods_that_are_not_whole_ticks_are_refused() {
        let p = UnitParams {
            t_del_s: 0.25,
            ..quiet()
        };
        let e = UnitModel::new(&p, 0.1, 0, &agents(2, |j| j as f64))
            .err()
            .unwrap();
        assert!(e.to_string().contains("unit.t_del_s"), "{e}");
    }
}

mod noise {
    use super::*;
    use coflyers_sim::unit::gps::LAMBDA_PER_S;

    /// Stationary covariance of robotsim's GPS recursion per axis, from its definition:
    /// v' = (1 − λh) v − k h p + √(2λσh) ξ, p' = p + h v', with k = √(2λσ)/3 (SI).
    fn stationary(sigma: f64, h: f64) -> (f64, f64) {
        let l = LAMBDA_PER_S;
        let k = (2.0 * l * sigma).sqrt() / 3.0;
        let s = (2.0 * l * sigma * h).sqrt();
        let a = [[1.0 - k * h * h, h * (1.0 - l * h)], [-k * h, 1.0 - l * h]];
        let b = [h * s, s];
        let mut c = [[0.0; 2]; 2];
        for _ in 0..200_000 {
            let mut n = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    let mut x = b[i] * b[j];
                    for p in 0..2 {
                        for q in 0..2 {
                            x += a[i][p] * c[p][q] * a[j][q];
                        }
                    }
                    n[i][j] = x;
                }
            }
            c = n;
        }
        (c[0][0], c[1][1])
    }

    #[test]
    fn gps_errors_have_the_stationary_variances_of_their_definition() {
        let (sigma_xy, sigma_z, h) = (0.005, 0.002, 0.2);
        let p = UnitParams {
            t_del_s: 0.0,
            t_gps_s: h,
            sigma_gps_xy: sigma_xy,
            sigma_gps_z: sigma_z,
            r_c_m: 1.0,
            ..quiet()
        };
        let n = 200;
        let truth = agents(n, |_| 0.0);
        let mut u = UnitModel::new(&p, h, 11, &truth).unwrap();
        // Axes x, y (σ_xy) and z (σ_z); own and broadcast errors are independent processes.
        let mut sums = [[0.0f64; 2]; 3];
        let mut count = 0usize;
        let mut cross = 0.0;
        for r in 0..6000 {
            u.observe(&truth);
            if r >= 1000 && r % 25 == 0 {
                for (own, shared) in u.own_errors().iter().zip(u.shared_errors()) {
                    for e in [own, shared] {
                        for (k, sum) in sums.iter_mut().enumerate() {
                            sum[0] += e.position_m[k].powi(2);
                            sum[1] += e.velocity_mps[k].powi(2);
                        }
                    }
                    cross += own.position_m[0] * shared.position_m[0];
                    count += 2;
                }
            }
        }
        for (k, sigma) in [(0, sigma_xy), (1, sigma_xy), (2, sigma_z)] {
            let (want_p, want_v) = stationary(sigma, h);
            let (got_p, got_v) = (sums[k][0] / count as f64, sums[k][1] / count as f64);
            assert!(
                (got_p / want_p - 1.0).abs() < 0.06,
                "axis {k}: position variance {got_p}, definition {want_p}"
            );
            assert!(
                (got_v / want_v - 1.0).abs() < 0.06,
                "axis {k}: velocity variance {got_v}, definition {want_v}"
            );
            // And the continuous-time limit: ⟨v²⟩ = σ.
            assert!(
                (want_v / sigma - 1.0).abs() < 0.1,
                "{want_v} vs σ = {sigma}"
            );
        }
        // Own and broadcast errors are uncorrelated.
        let (var_p, _) = stationary(sigma_xy, h);
        assert!((cross / (count as f64 / 2.0)).abs() < 0.05 * var_p);
    }

    #[test]
    fn outer_noise_has_sd_sqrt_2_sigma_dt() {
        let p = UnitParams {
            sigma_outer_xy: 0.2,
            sigma_outer_z: 0.05,
            ..quiet()
        };
        let mut u = UnitModel::new(&p, 0.1, 3, &agents(1, |_| 0.0)).unwrap();
        let dt = 0.01;
        let draws = 200_000;
        let mut sq = [0.0; 3];
        let mut mean = [0.0; 3];
        for _ in 0..draws {
            let mut v = [0.0; 3];
            u.perturb_velocity(dt, &mut v);
            for k in 0..3 {
                sq[k] += v[k] * v[k];
                mean[k] += v[k];
            }
        }
        for (k, sigma) in [(0, 0.2), (1, 0.2), (2, 0.05)] {
            let want = 2.0 * sigma * dt;
            let got = sq[k] / draws as f64;
            assert!(
                (got / want - 1.0).abs() < 0.015,
                "axis {k}: {got} vs {want}"
            );
            assert!((mean[k] / draws as f64).abs() < 4.0 * (want / draws as f64).sqrt());
        }
    }
}

mod loss {
    use super::*;

    #[test]
    fn packets_are_lost_with_probability_ratio_d_over_d_loss_squared() {
        let (ratio, d_loss) = (0.6, 80.0);
        let p = UnitParams {
            t_del_s: 0.0,
            t_gps_s: 0.1,
            r_c_m: 100.0,
            packet_loss_ratio: ratio,
            packet_loss_distance_m: d_loss,
            ..quiet()
        };
        // Observer 0 at the origin; neighbours at 10, 40, 70, 95 and (out of range) 120 m.
        let distances = [0.0, 10.0, 40.0, 70.0, 95.0, 120.0];
        let truth = agents(distances.len(), |j| distances[j]);
        let mut u = UnitModel::new(&p, 0.1, 5, &truth).unwrap();
        let refreshes = 40_000;
        let mut heard = [0usize; 6];
        for _ in 0..refreshes {
            u.observe(&truth);
            for &j in u.heard(0) {
                heard[j as usize] += 1;
            }
        }
        for j in 1..5 {
            let lost = ratio * (distances[j] / d_loss).powi(2);
            let want = 1.0 - lost.min(1.0);
            let got = heard[j] as f64 / refreshes as f64;
            let sd = (want * (1.0 - want) / refreshes as f64).sqrt();
            assert!(
                (got - want).abs() < 4.0 * sd + 1e-12,
                "d = {}: {got} vs {want}",
                distances[j]
            );
        }
        assert_eq!(heard[5], 0, "beyond R_C");
        assert_eq!(heard[0], 0, "an agent does not hear itself");
    }
}

mod world {
    use std::path::Path;
    use std::sync::Mutex;

    use coflyers_abi::host::PluginInstance;
    use coflyers_abi::{
        Capacity, ControlMode, Input, ParamSpec, RandomSource, StepError, SwarmAlgorithm,
        UpperCommand,
    };
    use coflyers_sim::scenario::{Override, load_file};
    use coflyers_sim::world::World;

    /// (time, dt, own x of agent 1, received x of agent 1, agent 0 hears 1).
    type Call = (f64, f64, f64, f64, bool);

    /// One entry per plugin call.
    static CALLS: Mutex<Vec<Call>> = Mutex::new(Vec::new());
    /// The probe tests share CALLS.
    static SERIAL: Mutex<()> = Mutex::new(());

    /// Flies every agent at 1 m/s along +x and records what it sees.
    struct Probe;

    impl SwarmAlgorithm for Probe {
        const NAME: &'static str = "probe";
        const VERSION: &'static str = "0";
        const DESCRIPTION: &'static str = "records its inputs";
        const PARAMS: &'static [ParamSpec] = &[];
        fn create(_: &[f64], _: Capacity) -> Result<Self, StepError> {
            Ok(Self)
        }
        fn step(
            &mut self,
            input: &Input<'_>,
            _: &mut RandomSource,
            out: &mut [UpperCommand],
        ) -> Result<(), StepError> {
            CALLS.lock().unwrap().push((
                input.time_s,
                input.dt_s,
                input.own(1).position_m[0],
                input.agents[1].position_m[0],
                input.hears(0, 1),
            ));
            for (i, c) in out.iter_mut().enumerate() {
                *c = UpperCommand {
                    mode: ControlMode::VELOCITY_HORIZONTAL,
                    position_m: [0.0, 0.0, input.own(i).position_m[2]],
                    velocity_mps: [1.0, 0.0, 0.0],
                    ..UpperCommand::default()
                };
            }
            Ok(())
        }
    }

    static PROBE: coflyers_abi::PluginVTable = coflyers_abi::plugin::shims::vtable::<Probe>();

    fn configs() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"))
    }

    fn world(
        file: &str,
        overrides: &[&str],
        plugin: &'static coflyers_abi::PluginVTable,
        specs: &[ParamSpec],
    ) -> World {
        let ov: Vec<Override> = overrides
            .iter()
            .map(|s| Override::parse(s).unwrap())
            .collect();
        let s = load_file(&configs().join(file), &ov).unwrap();
        let name = s.swarm_algorithm_type.clone();
        World::new(&s, &name, specs, &mut |v, c| {
            // SAFETY: static vtable.
            unsafe { PluginInstance::create(plugin, v, c) }
                .map(|p| Box::new(p) as _)
                .map_err(|e| e.to_string())
        })
        .unwrap()
    }

    /// Flies the probe over two point masses without noise; returns its calls.
    fn probe_calls(t_gps: &str, t_del: &str) -> Vec<Call> {
        CALLS.lock().unwrap().clear();
        let mut w = world(
            "robotsim_default.toml",
            &[
                "swarm_algorithm_type=\"probe\"",
                "number=2",
                "time_max=20",
                "sample_time_control_upper=0.1",
                t_gps,
                t_del,
                "unit.sigma_gps_xy=0",
                "unit.sigma_outer_xy=0",
                "initial.min_m=[0, 0, 10]",
                "initial.max_m=[10, 0, 10]",
            ],
            &PROBE,
            &[],
        );
        w.set_record_trajectory(false);
        while w.step().unwrap() {}
        CALLS.lock().unwrap().clone()
    }

    #[test]
    fn the_plugin_runs_exactly_every_t_gps() {
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let calls = probe_calls("unit.t_gps_s=0.3", "unit.t_del_s=0.5");
        // Upper ticks at 0, then (as in the original's loop) 0.09, 0.19, … s: a refresh at every
        // third, so after the one at t = 0 the calls are exactly t_GPS = 0.3 s apart.
        assert_eq!(calls.len(), 67);
        assert_eq!(calls[0].0, 0.0);
        for (k, &(t, dt, ..)) in calls.iter().enumerate().skip(1) {
            let want = calls[1].0 + 0.3 * (k - 1) as f64;
            assert!((t - want).abs() < 1e-9, "call {k} at {t}, want {want}");
            assert_eq!(dt, 0.3);
        }
        assert!((calls[1].0 - 0.29).abs() < 1e-9);
    }

    #[test]
    fn the_plugin_sees_neighbours_exactly_t_del_late() {
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        // A refresh every upper tick (0.1 s), delay 0.5 s = 5 ticks: what agent 0 receives of
        // agent 1 is what agent 1 measured of itself 5 calls before (its start before t = 0).
        let calls = probe_calls("unit.t_gps_s=0.1", "unit.t_del_s=0.5");
        assert_eq!(calls.len(), 201);
        let mut moved = false;
        for k in 0..calls.len() {
            let (t, _, _, received, hears) = calls[k];
            assert!(hears);
            let then = calls[k.saturating_sub(5)];
            assert_eq!(received, then.2, "call {k}");
            if k > 5 {
                assert!(
                    (t - then.0 - 0.5).abs() < 1e-9,
                    "call {k}: {t} vs {}",
                    then.0
                );
            }
            moved |= received != calls[k].2;
        }
        assert!(moved, "the agents must move for the delay to show");
    }

    #[test]
    fn robotsim_default_flies_deterministically_at_its_speed() {
        let run = || {
            let mut w = world(
                "robotsim_default.toml",
                &["time_max=120"],
                vasarhelyi::vtable(),
                &vasarhelyi::PARAMS,
            );
            w.run(&mut |_, _| {}).unwrap();
            w
        };
        let (a, b) = (run(), run());
        assert_eq!(a.trajectory().states, b.trajectory().states);
        assert_eq!(a.faults(), 0);
        let m = a.metrics();
        // The agents cruise near V_Flock (phi_vel is the mean speed over v_flock) under the
        // unit model's delay and noise, without collisions.
        let vel = m.names.iter().position(|n| n == "phi_vel").unwrap();
        let coll = m.names.iter().position(|n| n == "phi_coll").unwrap();
        let last = &m.values[m.values.len() - m.names.len()..];
        assert!((last[vel] - 1.0).abs() < 0.2, "final phi_vel {}", last[vel]);
        assert_eq!(last[coll], 0.0);
        assert!(a.unit().is_some());
    }
}
