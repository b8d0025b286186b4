//! A plugin's NaN, unknown mode, error or panic stops nothing silently: the world names the
//! plugin, time and drone, switches the affected drones to hover, and can be stepped on.

use coflyers_abi::host::PluginInstance;
use coflyers_abi::plugin::shims;
use coflyers_abi::{
    Capacity, ControlMode, Input, ParamSpec, PluginVTable, RandomSource, StepError, SwarmAlgorithm,
    UpperCommand,
};
use coflyers_sim::scenario::{Override, Scenario, load_file};
use coflyers_sim::world::{World, WorldError};

/// Flies mode 7 at 0.1 m/s; drone 3 gets NaN from t = 1 s; everyone panics from t = 2 s.
struct Faulty;

impl SwarmAlgorithm for Faulty {
    const NAME: &'static str = "faulty";
    const VERSION: &'static str = "1";
    const DESCRIPTION: &'static str = "misbehaves on schedule";
    const PARAMS: &'static [ParamSpec] =
        &[ParamSpec::new("bad_mode_at", "s", 100.0, 0.0, 1000.0, "")];

    fn create(_: &[f64], _: Capacity) -> Result<Self, StepError> {
        Ok(Faulty)
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        _: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        if input.time_s >= 2.0 {
            panic!("faulty plugin panics");
        }
        for (i, (a, c)) in input.agents.iter().zip(out.iter_mut()).enumerate() {
            *c = UpperCommand {
                mode: ControlMode::VELOCITY_HORIZONTAL,
                position_m: [a.position_m[0], a.position_m[1], 1.0],
                velocity_mps: [0.1, 0.0, 0.0],
                ..Default::default()
            };
            if i == 3 && input.time_s >= 1.0 {
                c.velocity_mps[0] = f64::NAN;
            }
        }
        Ok(())
    }
}

static FAULTY: PluginVTable = shims::vtable::<Faulty>();

fn scenario(extra: &[&str]) -> Scenario {
    let path = format!(
        "{}/../../configs/vasarhelyi.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut ov: Vec<Override> = ["time_max=3", "number=6", "swarm_algorithm_type=\"faulty\""]
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    ov.extend(extra.iter().map(|s| Override::parse(s).unwrap()));
    load_file(path.as_ref(), &ov).unwrap()
}

fn world(s: &Scenario) -> Result<World, WorldError> {
    let specs: Vec<ParamSpec> = Faulty::PARAMS.to_vec();
    World::new(s, "faulty", &specs, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(&FAULTY, v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
}

#[test]
fn nan_for_one_drone_hovers_that_drone_and_names_it() {
    let mut w = world(&scenario(&[])).unwrap();
    let err = loop {
        match w.step() {
            Ok(true) => continue,
            Ok(false) => panic!("no fault reported"),
            Err(e) => break e,
        }
    };
    let msg = err.to_string();
    assert!(
        matches!(err, WorldError::PluginOutput { drone: 3, .. }),
        "{msg}"
    );
    assert!(
        msg.contains("faulty") && msg.contains("drone 3") && msg.contains("hovers"),
        "{msg}"
    );
    assert!(
        // Upper ticks see time (40k - 1)·dt: the first one at or after 1 s is 1.0975 s.
        (w.time_s() - 1.0975).abs() < 1e-9,
        "fault at t = {}",
        w.time_s()
    );
    let cmds = w.commands();
    assert_eq!(cmds[3].mode, ControlMode::HOVER);
    assert!(cmds[3].is_finite());
    assert_eq!(cmds[2].mode, ControlMode::VELOCITY_HORIZONTAL);
    assert_eq!(w.faults(), 1);
}

#[test]
fn a_panic_is_caught_and_everyone_hovers() {
    let mut w = world(&scenario(&[])).unwrap();
    let mut last = None;
    loop {
        match w.step() {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => last = Some(e),
        }
    }
    let e = last.expect("the panic must be reported");
    assert!(matches!(e, WorldError::PluginStep { .. }), "{e}");
    assert!(e.to_string().contains("panicked"), "{e}");
    assert!(w.commands().iter().all(|c| c.mode == ControlMode::HOVER));
    // The simulation itself stayed finite.
    let mut rows = [0.0; 17];
    for i in 0..6 {
        let n = w.motion().state_rows(i, &mut rows);
        assert!(rows[..n].iter().all(|v| v.is_finite()));
    }
}

#[test]
fn parameters_are_checked_against_the_declaration() {
    let e = world(&scenario(&["swarm.faulty.bad_mode_at=-1"]))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("swarm.faulty.bad_mode_at") && e.contains("outside"),
        "{e}"
    );
    let e = world(&scenario(&["swarm.faulty.nope=1"]))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("swarm.faulty.nope") && e.contains("no parameter"),
        "{e}"
    );
}
