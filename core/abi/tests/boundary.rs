//! The C boundary: panics and errors are caught and reported, bad vtables are refused, and
//! hand-over state round-trips.

use coflyers_abi::host::{HostError, PluginInstance, check_vtable};
use coflyers_abi::plugin::shims;
use coflyers_abi::{
    ArenaView, Capacity, ControlMode, EnvironmentView, Input, ParamSpec, PluginVTable,
    RandomSource, RandomStream, Status, StepError, SwarmAlgorithm, TerrainView, UpperCommand,
};

/// Panics at t ≥ 1, errors at t ≥ 2; counts its steps (the state it hands over).
struct Moody {
    gain: f64,
    steps: u64,
}

impl SwarmAlgorithm for Moody {
    const NAME: &'static str = "moody";
    const VERSION: &'static str = "1";
    const DESCRIPTION: &'static str = "test plugin";
    const PARAMS: &'static [ParamSpec] = &[ParamSpec::new("gain", "1", 1.0, 0.0, 10.0, "gain")];

    fn create(params: &[f64], _capacity: Capacity) -> Result<Self, StepError> {
        if params[0] > 5.0 {
            return Err(StepError::msg("gain too large for moody"));
        }
        Ok(Self {
            gain: params[0],
            steps: 0,
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        self.steps += 1;
        if input.time_s >= 2.0 {
            return Err(StepError::msg("refusing after t = 2"));
        }
        if input.time_s >= 1.0 {
            panic!("moody panics");
        }
        for (a, c) in input.agents.iter().zip(out) {
            c.mode = ControlMode::VELOCITY;
            c.velocity_mps = [self.gain * a.velocity_mps[0], random.uniform(), 0.0];
        }
        Ok(())
    }

    fn save_state(&self, buf: &mut [u8]) -> Result<Option<usize>, StepError> {
        buf.get_mut(..8)
            .ok_or(StepError::msg("small"))?
            .copy_from_slice(&self.steps.to_le_bytes());
        Ok(Some(8))
    }

    fn restore_state(&mut self, buf: &[u8]) -> Result<(), StepError> {
        let b: [u8; 8] = buf
            .try_into()
            .map_err(|_| StepError::invalid_input("8 bytes expected"))?;
        self.steps = u64::from_le_bytes(b);
        Ok(())
    }
}

static VTABLE: PluginVTable = shims::vtable::<Moody>();

fn env() -> EnvironmentView {
    EnvironmentView {
        arena: ArenaView::default(),
        shills: core::ptr::null(),
        n_shills: 0,
        n_obstacles: 0,
        obstacles: core::ptr::null(),
        faces: core::ptr::null(),
        n_faces: 0,
        has_terrain: 0,
        terrain: TerrainView {
            heights_m: core::ptr::null(),
            rows: 0,
            cols: 0,
            origin_m: [0.0; 3],
            cell_m: [0.0; 3],
        },
    }
}

struct Fixed(f64);

impl RandomStream for Fixed {
    fn uniform(&mut self) -> f64 {
        self.0
    }
    fn normal(&mut self) -> f64 {
        0.0
    }
}

#[allow(clippy::result_large_err)] // HostError is allocation-free by design
fn create(gain: f64) -> Result<PluginInstance, HostError> {
    // SAFETY: static vtable.
    unsafe {
        PluginInstance::create(
            &VTABLE,
            &[gain],
            Capacity {
                max_agents: 4,
                max_shills: 0,
            },
        )
    }
}

#[test]
fn steps_use_the_host_stream_and_buffers() {
    let mut p = create(2.0).unwrap();
    assert_eq!((p.name(), p.params().len()), ("moody", 1));
    let agents = [coflyers_abi::AgentObservation {
        velocity_mps: [0.5, 0.0, 0.0],
        ..Default::default()
    }; 3];
    let mut out = [UpperCommand::default(); 3];
    let mut rng = Fixed(0.25);
    p.step(
        0.0,
        0.1,
        &agents,
        &env(),
        None,
        RandomSource::lend(&mut rng),
        &mut out,
    )
    .unwrap();
    assert!(
        out.iter()
            .all(|c| c.velocity_mps == [1.0, 0.25, 0.0] && c.mode == ControlMode::VELOCITY)
    );
}

#[test]
fn panics_and_errors_are_caught_and_named() {
    let mut p = create(1.0).unwrap();
    let agents = [coflyers_abi::AgentObservation::default(); 2];
    let mut out = [UpperCommand::default(); 2];
    let e = p
        .step(
            1.0,
            0.1,
            &agents,
            &env(),
            None,
            RandomSource::none(),
            &mut out,
        )
        .unwrap_err();
    assert!(
        matches!(
            e,
            HostError::Plugin {
                status: Status::PANIC,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("panicked"), "{e}");
    // The instance survives a caught panic.
    let e = p
        .step(
            2.0,
            0.1,
            &agents,
            &env(),
            None,
            RandomSource::none(),
            &mut out,
        )
        .unwrap_err();
    assert!(e.to_string().contains("refusing after t = 2"), "{e}");
    let e = p
        .step(
            0.0,
            0.1,
            &agents,
            &env(),
            None,
            RandomSource::none(),
            &mut out[..1],
        )
        .unwrap_err();
    assert!(matches!(
        e,
        HostError::BufferMismatch {
            agents: 2,
            commands: 1
        }
    ));
    let five = [coflyers_abi::AgentObservation::default(); 5];
    let e = p
        .step(
            0.0,
            0.1,
            &five,
            &env(),
            None,
            RandomSource::none(),
            &mut [UpperCommand::default(); 5],
        )
        .unwrap_err();
    assert!(matches!(
        e,
        HostError::TooManyAgents {
            agents: 5,
            capacity: 4
        }
    ));
}

#[test]
fn create_errors_and_parameter_counts_are_reported() {
    let e = create(6.0).err().unwrap();
    assert!(e.to_string().contains("gain too large"), "{e}");
    // SAFETY: static vtable.
    let e = unsafe { PluginInstance::create(&VTABLE, &[1.0, 2.0], Capacity::default()) }
        .err()
        .unwrap();
    assert!(matches!(
        e,
        HostError::ParamCount {
            given: 2,
            declared: 1
        }
    ));
}

#[test]
fn foreign_layouts_are_refused() {
    assert!(check_vtable(&VTABLE).is_ok());
    let mut vt = VTABLE;
    vt.layout_hash ^= 1;
    assert!(matches!(
        check_vtable(&vt),
        Err(HostError::LayoutHash { .. })
    ));
    let mut vt = VTABLE;
    vt.abi_version += 1;
    assert!(matches!(
        check_vtable(&vt),
        Err(HostError::AbiVersion { .. })
    ));
    let mut vt = VTABLE;
    vt.vtable_size -= 8;
    assert!(matches!(
        check_vtable(&vt),
        Err(HostError::VTableSize { .. })
    ));
}

#[test]
fn state_hands_over_between_instances() {
    let mut a = create(1.0).unwrap();
    let agents = [coflyers_abi::AgentObservation::default(); 1];
    let mut out = [UpperCommand::default(); 1];
    for _ in 0..3 {
        a.step(
            0.0,
            0.1,
            &agents,
            &env(),
            None,
            RandomSource::none(),
            &mut out,
        )
        .unwrap();
    }
    let mut buf = [0u8; 64];
    let n = a.save_state(&mut buf).unwrap().unwrap();
    let mut b = create(1.0).unwrap();
    b.restore_state(&buf[..n]).unwrap();
    let mut again = [0u8; 64];
    assert_eq!(b.save_state(&mut again).unwrap(), Some(8));
    assert_eq!(u64::from_le_bytes(again[..8].try_into().unwrap()), 3);
    assert!(b.restore_state(&buf[..3]).is_err());
}
