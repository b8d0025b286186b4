//! Shape checks of the recorded inputs, so writers can index without panicking.

use coflyers_sim::record::{MetricSeries, Trajectory};

use crate::LabError;

/// Checks `states.len() == n_agents * times_s.len()`.
pub(crate) fn trajectory(t: &Trajectory) -> Result<(), LabError> {
    let expected = t.n_agents.checked_mul(t.times_s.len());
    if expected != Some(t.states.len()) {
        return Err(LabError::InvalidInput(format!(
            "trajectory has {} states for {} agents × {} frames",
            t.states.len(),
            t.n_agents,
            t.times_s.len()
        )));
    }
    Ok(())
}

/// Checks `values.len() == names.len() * times_s.len()`.
pub(crate) fn metrics(m: &MetricSeries) -> Result<(), LabError> {
    let expected = m.names.len().checked_mul(m.times_s.len());
    if expected != Some(m.values.len()) {
        return Err(LabError::InvalidInput(format!(
            "metric series has {} values for {} metrics × {} steps",
            m.values.len(),
            m.names.len(),
            m.times_s.len()
        )));
    }
    Ok(())
}
