//! The findings' words, kept as data beside the numbers: `findings.yaml`
//! holds each finding's claim, our numbers' line and its note as templates
//! whose `{name}`s the checks fill with their formatted values.

use std::sync::OnceLock;

use serde::Deserialize;

/// One finding's texts.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Texts {
    /// What the reference shows.
    pub claim: String,
    /// Our numbers.
    pub ours: String,
    /// What else the numbers may say.
    #[serde(default)]
    pub note: String,
}

/// The non-inferiority finding's texts: the whole, and its parts.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NonInferiorityTexts {
    pub claim: String,
    pub ours: String,
    /// One margin.
    pub margin: String,
    /// One measure's result.
    pub measure: String,
    /// One measure with too few subjects.
    pub too_few: String,
    /// The protocol's reason for its margins.
    pub reason: String,
    /// The comparator is not better.
    pub not_better: String,
    /// An interval passes its margin.
    pub wide: String,
}

/// Every finding a reproduction checks.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Findings {
    pub accuracy_order: Texts,
    pub rmse_order: Texts,
    pub monotonicity: Texts,
    pub below_calibration: Texts,
    pub hardest_walking: Texts,
    pub torque_rate_order: Texts,
    pub blend_force: Texts,
    pub non_inferiority: NonInferiorityTexts,
    pub online_accuracy: Texts,
    pub online_rmse: Texts,
}

/// The findings' texts, read once from the embedded `findings.yaml`.
pub(super) fn findings() -> &'static Findings {
    static FINDINGS: OnceLock<Findings> = OnceLock::new();
    FINDINGS.get_or_init(|| {
        // Embedded and tested: a failure here is a build defect, not input.
        serde_saphyr::from_str(include_str!("findings.yaml"))
            .unwrap_or_else(|e| panic!("src/reproduce/findings.yaml: {e}"))
    })
}

/// `template` with each `{name}` of `values` replaced by its value.
pub(super) fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out = String::with_capacity(template.len() + 32);
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let value = after.find('}').and_then(|close| {
            let name = &after[..close];
            values
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| (*v, close))
        });
        match value {
            Some((v, close)) => {
                out.push_str(v);
                rest = &after[close + 1..];
            }
            None => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}
