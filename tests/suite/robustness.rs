//! No input, however malformed, makes a reader panic.

use exobench::check::{check_file, CheckOptions};
use exobench::format::table::parse_csv;
use exobench::format::yaml::Yaml;
use exobench::format::{GaitEvents, TimeColumn};
use exobench::pi::PiFile;
use proptest::prelude::*;
use std::path::Path;

use super::common::{tmp, write};

const SAMPLES: [&str; 6] = [
    "time;l_hip_y;l_knee_y;l_ankle_y;r_hip_y;r_knee_y;r_ankle_y\n0;1;2;3;4;5;6\n0.01;1;2;3;4;5;6\n",
    "l_heel_strike:\n- 0.75\n- 2.1\nl_toe_off: [1.6, 3.0]\nr_heel_strike: [0.90 1.68 2.8]\nr_toe_off:\n  1.3\n  2.5\n",
    "type: 'matrix'\nrow_label: [a, b]\ncol_label: [c]\nvalue: [[1], [2]]\n",
    "type: vector_of_vector\nlabel: [x]\nvalue:\n  - label: [a, b]\n    value: [1, NaN]\n",
    "r_heel_strike,l_heel_strike,r_toe_off,l_toe_off\n458,406,,\n568,509,,\n,,520,464\n",
    "type: 'matrix'\nvalue: [1 2; 3 4]\n",
];

fn feed(bytes: &[u8]) {
    let p = Path::new("fuzz");
    let _ = parse_csv(bytes, p, TimeColumn::Required);
    let _ = parse_csv(bytes, p, TimeColumn::Optional);
    if let Ok(text) = std::str::from_utf8(bytes) {
        if let Ok(doc) = Yaml::parse(text, p) {
            let _ = GaitEvents::from_yaml(&doc, p);
            let _ = PiFile::from_yaml(&doc, p);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        feed(&bytes);
    }

    #[test]
    fn truncated_and_mutated_files_never_panic(
        which in 0..SAMPLES.len(),
        cut in 0usize..400,
        flips in proptest::collection::vec((0usize..400, any::<u8>()), 0..4),
    ) {
        let mut b = SAMPLES[which].as_bytes().to_vec();
        b.truncate(cut.min(b.len()));
        for (i, v) in flips {
            if !b.is_empty() {
                let n = b.len();
                b[i % n] = v;
            }
        }
        feed(&b);
    }
}

#[test]
fn check_never_panics_on_truncated_files() {
    let dir = tmp();
    let names = [
        "subject_01_cond_01_run_01_jointAngles.csv",
        "subject_01_cond_01_run_01_gaitEvents.yaml",
        "pi_matrix.yaml",
        "pi_vov.yaml",
        "gaitEvents_frames.csv",
        "pi_octave.yaml",
    ];
    for (text, name) in SAMPLES.iter().zip(names) {
        for cut in 0..text.len() {
            let p = write(dir.path(), name, &text[..cut]);
            let _ = check_file(&p, &CheckOptions::default());
        }
    }
}
