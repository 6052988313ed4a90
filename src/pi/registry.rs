//! From a PI definition to its running indicator: the one place that knows
//! which code computes which definition id.

use std::collections::BTreeMap;
use std::path::Path;

use crate::config::pi_definition::{Definition, Param};
use crate::error::{Error, Result};
use crate::names::pi as pin;
use crate::pi::force::InteractionForce;
use crate::pi::phase::{Monotonicity, PhaseAccuracy, PhaseConfusion, PhaseOverTime, PhaseRmse};
use crate::pi::sample::TrialSample;
use crate::pi::torque::TransitionTorqueJerk;
use crate::pi::Indicator;

/// A trial indicator behind one type.
pub type TrialIndicator = Box<dyn Indicator<Sample = TrialSample> + Send>;

/// The trial indicator of `def`, with its parameters (definition defaults,
/// then `overrides` from `overrides_file`, the protocol). Gait-event PIs
/// are not trial indicators: None.
pub fn build(
    def: &Definition,
    overrides: &BTreeMap<String, Param>,
    overrides_file: &Path,
) -> Result<Option<TrialIndicator>> {
    if let Some(k) = overrides.keys().find(|k| !def.parameters.contains_key(*k)) {
        return Err(Error::in_field(
            overrides_file,
            format!("pi_parameters.{}.{k}", def.id),
            format!(
                "{} declares no such parameter (it has: {})",
                def.path.display(),
                def.parameters
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let n = |k: &str| def.number(k, overrides);
    let pi: TrialIndicator = match def.id.as_str() {
        pin::PHASE_ACCURACY => Box::new(PhaseAccuracy::new(n("theta")?)),
        pin::PHASE_CONFUSION => Box::new(PhaseConfusion::new(n("theta")?)),
        pin::PHASE_RMSE => Box::new(PhaseRmse::new()),
        pin::PHASE_OVER_TIME => Box::new(PhaseOverTime::new(
            n("theta")?,
            n("window_s")?,
            n("step_s")?,
        )),
        pin::MONOTONICITY => Box::new(Monotonicity::new(n("cycle_fraction")?)),
        pin::TRANSITION_TORQUE_JERK => Box::new(TransitionTorqueJerk::new(n("window_s")?)),
        pin::INTERACTION_FORCE => Box::new(InteractionForce::new(n("window_s")?)),
        _ => return Ok(None),
    };
    Ok(Some(pi))
}
