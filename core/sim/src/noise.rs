//! The noise module: what the swarm algorithm sees differs from the truth by additive Gaussian
//! velocity noise (positions stay exact, spec §5.1). Drawn every motion step for every agent, as
//! in the original, from the scenario's normal stream.

use coflyers_abi::AgentObservation;

use crate::rng::SimRng;

/// Replaces `noisy` with `truth` plus N(0, std²) on each velocity component.
///
/// With `std = 0` nothing is drawn (normal draws have their own stream, so skipping them
/// cannot shift any other draw).
pub fn add_velocity_noise(
    truth: &[AgentObservation],
    std_mps: f64,
    rng: &mut SimRng,
    noisy: &mut [AgentObservation],
) {
    noisy.copy_from_slice(truth);
    if std_mps == 0.0 {
        return;
    }
    for a in noisy.iter_mut() {
        for k in 0..3 {
            a.velocity_mps[k] += std_mps * rng.normal();
        }
    }
}
