//! A hash of the memory layout of every type that crosses the boundary, so a host refuses a
//! plugin built against a different layout even if the ABI version was not bumped.

use core::mem::{align_of, offset_of, size_of};

use crate::command::UpperCommand;
use crate::env::{
    ArenaView, EnvironmentView, Face, LidarView, ObstacleView, ShillAgent, TerrainView,
};
use crate::observation::{AgentObservation, ObserverView};
use crate::params::ParamSpec;
use crate::random::RandomSource;
use crate::text::{ErrorText, StrRef};
use crate::vtable::{CreateInfo, PluginVTable, StepInput, StepOutput};

const fn fnv1a(mut h: u64, v: u64) -> u64 {
    let bytes = v.to_le_bytes();
    let mut i = 0;
    while i < 8 {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}

const fn fold(mut h: u64, items: &[usize]) -> u64 {
    let mut i = 0;
    while i < items.len() {
        h = fnv1a(h, items[i] as u64);
        i += 1;
    }
    h
}

/// FNV-1a over sizes, alignments and field offsets of all boundary types.
pub const LAYOUT_HASH: u64 = fold(
    0xcbf2_9ce4_8422_2325,
    &[
        size_of::<StrRef>(),
        size_of::<ErrorText>(),
        offset_of!(ErrorText, bytes),
        size_of::<AgentObservation>(),
        align_of::<AgentObservation>(),
        offset_of!(AgentObservation, position_m),
        offset_of!(AgentObservation, velocity_mps),
        offset_of!(AgentObservation, acceleration_mps2),
        offset_of!(AgentObservation, attitude_rad),
        size_of::<UpperCommand>(),
        offset_of!(UpperCommand, position_m),
        offset_of!(UpperCommand, yaw_rad),
        offset_of!(UpperCommand, velocity_mps),
        offset_of!(UpperCommand, yaw_rate_radps),
        offset_of!(UpperCommand, acceleration_mps2),
        offset_of!(UpperCommand, yaw_acceleration_radps2),
        size_of::<ArenaView>(),
        offset_of!(ArenaView, walled_axes),
        size_of::<ShillAgent>(),
        size_of::<Face>(),
        size_of::<ObstacleView>(),
        offset_of!(ObstacleView, first_face),
        size_of::<TerrainView>(),
        offset_of!(TerrainView, origin_m),
        size_of::<LidarView>(),
        offset_of!(LidarView, ranges_m),
        size_of::<EnvironmentView>(),
        offset_of!(EnvironmentView, shills),
        offset_of!(EnvironmentView, obstacles),
        offset_of!(EnvironmentView, faces),
        offset_of!(EnvironmentView, terrain),
        size_of::<ParamSpec>(),
        offset_of!(ParamSpec, default),
        size_of::<RandomSource>(),
        size_of::<CreateInfo>(),
        size_of::<StepInput>(),
        offset_of!(StepInput, agents),
        offset_of!(StepInput, lidar),
        offset_of!(StepInput, random),
        offset_of!(StepInput, view),
        size_of::<ObserverView>(),
        offset_of!(ObserverView, heard_offsets),
        offset_of!(ObserverView, heard),
        size_of::<StepOutput>(),
        offset_of!(StepOutput, error),
        size_of::<PluginVTable>(),
        offset_of!(PluginVTable, create),
        offset_of!(PluginVTable, restore_state),
    ],
);
