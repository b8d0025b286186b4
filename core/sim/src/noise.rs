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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::RngKind;

    #[test]
    fn noise_is_gaussian_on_velocity_only() {
        let truth: Vec<AgentObservation> = (0..20_000)
            .map(|i| AgentObservation {
                id: i,
                position_m: [i as f64, 1.0, 2.0],
                velocity_mps: [0.1, -0.2, 0.3],
                ..Default::default()
            })
            .collect();
        let mut noisy = truth.clone();
        let mut rng = SimRng::new(RngKind::Fast, 5);
        add_velocity_noise(&truth, 0.05, &mut rng, &mut noisy);
        for k in 0..3 {
            let d: Vec<f64> = noisy
                .iter()
                .zip(&truth)
                .map(|(n, t)| n.velocity_mps[k] - t.velocity_mps[k])
                .collect();
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let std = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
            assert!(
                mean.abs() < 2e-3 && (std - 0.05).abs() < 2e-3,
                "axis {k}: mean {mean} std {std}"
            );
        }
        assert!(
            noisy
                .iter()
                .zip(&truth)
                .all(|(n, t)| n.position_m == t.position_m && n.id == t.id)
        );
        let uniform_before = rng.uniform_draws();
        add_velocity_noise(&truth, 0.0, &mut rng, &mut noisy);
        assert_eq!(noisy, truth, "zero noise must give the truth");
        assert_eq!(rng.uniform_draws(), uniform_before);
    }
}
