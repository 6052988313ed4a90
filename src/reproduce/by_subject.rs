//! Measures by subject: each subject's value of a PI, their mean ± sd over
//! subjects, and a closed-loop trial's measures by name.

use std::collections::BTreeMap;

use crate::names::{pi as pin, ACTUATED_JOINTS, CUFFS};
use crate::pi::aggregate::Score;
use crate::stats::MeanSd;

/// Values per subject id.
pub(super) type BySubject = BTreeMap<String, f64>;

/// The mean ± sd over subjects of values by subject.
pub(super) fn over(v: &BySubject) -> MeanSd {
    MeanSd::of_finite(&v.values().copied().collect::<Vec<_>>())
}

/// Values of `pi` at (`row`, `column`) by subject, for condition `cond`,
/// each the mean over `rows` when several rows are given.
pub(super) fn per_subject(
    scores: &[Score],
    cond: &str,
    pi: &str,
    rows: &[&str],
    column: &str,
) -> BySubject {
    let mut by: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for s in scores {
        if s.condition == cond && s.pi == pi && s.column == column && rows.contains(&s.row.as_str())
        {
            by.entry(s.subject.as_str()).or_default().push(s.value);
        }
    }
    by.into_iter()
        .map(|(s, v)| (s.to_owned(), v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

/// The measures of a closed-loop trial that its row shows and the paired
/// comparisons between controllers take, by subject.
#[derive(Debug, Clone, Default)]
pub(super) struct TrialMeasures {
    /// Phase accuracy (%).
    pub accuracy: BySubject,
    /// Phase RMSE.
    pub rmse: BySubject,
    /// Transition peak torque rate, mean over the actuated joints, N.m/s.
    pub peak_rate: BySubject,
    /// Interaction force RMS, mean over the cuffs, N.
    pub force_rms: BySubject,
}

impl TrialMeasures {
    /// Condition `cond`'s measures by subject.
    pub(super) fn of(cond: &str, scores: &[Score]) -> Self {
        let joints = ACTUATED_JOINTS;
        TrialMeasures {
            accuracy: per_subject(scores, cond, pin::PHASE_ACCURACY, &["all"], ""),
            rmse: per_subject(scores, cond, pin::PHASE_RMSE, &[""], ""),
            peak_rate: per_subject(
                scores,
                cond,
                pin::TRANSITION_TORQUE_JERK,
                &joints,
                pin::TRANSITION_PEAK_RATE,
            ),
            force_rms: per_subject(scores, cond, pin::INTERACTION_FORCE, &CUFFS, pin::FORCE_RMS),
        }
    }

    /// Each measure with its name in the paired comparisons.
    pub(super) fn named(&self) -> [(&'static str, &BySubject); 4] {
        [
            ("accuracy (%)", &self.accuracy),
            ("RMSE", &self.rmse),
            ("peak torque rate (N.m/s)", &self.peak_rate),
            ("interaction force RMS (N)", &self.force_rms),
        ]
    }
}
