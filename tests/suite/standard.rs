use exobench::format::trial::{read_joint_angles, AngleSource, AngleUnit};
use exobench::format::{read_standard, write_standard, FileKind, Table, Tolerance};
use exobench::names;

use super::common::{shared_data, tmp, write};

fn table(cols: &[&str], n: usize, f: impl Fn(usize, usize) -> f64) -> Table {
    let mut t = Table::with_columns(cols);
    for i in 0..n {
        let row: Vec<f64> = (0..cols.len()).map(|c| f(i, c)).collect();
        t.push_row(i as f64 / 100.0, &row);
    }
    t
}

#[test]
fn every_standard_type_round_trips() {
    let dir = tmp();
    let kinds = [
        FileKind::JointAngles,
        FileKind::JointTorques,
        FileKind::Insoles,
        FileKind::Wrench("l_thigh".into()),
        FileKind::Phase,
    ];
    for kind in kinds {
        let mut cols: Vec<&str> = kind.required().to_vec();
        cols.extend(kind.optional());
        let t = table(&cols, 50, |i, c| match kind {
            FileKind::Phase if c == 0 => [-1.0, 0.0, 1.0][i % 3],
            FileKind::Phase => ((i as f64) * 0.1).sin(),
            _ => (i * 7 + c) as f64 * 0.37 - 3.0,
        });
        let p = dir.path().join(format!(
            "subject_01_cond_01_run_01_{}.csv",
            kind.type_name()
        ));
        write_standard(&p, &kind, &t).unwrap();
        let back = read_standard(&p, kind.clone(), Tolerance::default()).unwrap();
        assert_eq!(back.table, t, "{}", kind.type_name());
        assert!((back.sampling.rate_hz - 100.0).abs() < 1e-6);
    }
    // The estimate column is optional.
    let t = table(&[names::PHASE], 10, |i, _| [-1.0, 0.0, 1.0][i % 3]);
    let p = dir.path().join("phase.csv");
    write_standard(&p, &FileKind::Phase, &t).unwrap();
    assert_eq!(
        read_standard(&p, FileKind::Phase, Tolerance::default())
            .unwrap()
            .table,
        t
    );
}

#[test]
fn writer_refuses_wrong_columns() {
    let dir = tmp();
    let t = table(&["l_hip_y"], 3, |_, _| 0.0);
    let e = write_standard(&dir.path().join("a.csv"), &FileKind::JointAngles, &t)
        .unwrap_err()
        .to_string();
    assert!(e.contains("jointAngles") && e.contains("l_knee_y"), "{e}");
}

#[test]
fn validation_errors_name_file_line_and_column() {
    let dir = tmp();
    let head = format!("time;{}\n", names::JOINT_ANGLE_COLUMNS.join(";"));
    let cases = [
        (
            format!("{head}0;1;2;3;4;5;6\n0.01;1;2;;4;5;6\n"),
            "l_ankle_y",
            ":3",
            "empty",
        ),
        (
            format!("{head}0;1;2;3;4;5;6\n0.01;1;2;3;4;5;400\n"),
            "r_ankle_y",
            ":3",
            "outside",
        ),
        (
            format!("{head}0;1;2;3;4;5;NaN\n0.01;1;2;3;4;5;6\n"),
            "r_ankle_y",
            ":2",
            "NaN",
        ),
        (
            "time;l_hip_y\n0;1\n0.01;2\n".to_owned(),
            "l_knee_y",
            "",
            "missing",
        ),
    ];
    for (i, (text, col, line, what)) in cases.iter().enumerate() {
        let p = write(dir.path(), &format!("c{i}_jointAngles.csv"), text);
        let e = read_standard(&p, FileKind::JointAngles, Tolerance::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("c{i}_jointAngles.csv{line}"))
                && e.contains(col)
                && e.contains(what),
            "{e}"
        );
    }
    let p = write(dir.path(), "phase.csv", "time;phase\n0;0\n0.01;0.5\n");
    let e = read_standard(&p, FileKind::Phase, Tolerance::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("phase.csv:3") && e.contains("-1, 0 or 1"), "{e}");
    // Text where a file type's column (required or optional) holds numbers
    // is an error at its first such cell, never a column dropped in silence.
    for (text, line, col) in [
        (
            "time;phase;phase_estimate\n0;0;0.1\n0.01;0;0.9x\n",
            ":3",
            "phase_estimate",
        ),
        (
            "time;phase;phase_estimate\n0;L;0.1\n0.01;0;0.2\n",
            ":2",
            "phase",
        ),
    ] {
        let p = write(dir.path(), "text_phase.csv", text);
        let e = read_standard(&p, FileKind::Phase, Tolerance::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("text_phase.csv{line}"))
                && e.contains(col)
                && e.contains("is not a number"),
            "{e}"
        );
    }
    // A column no file type names may hold text (a lab's labels).
    let p = write(
        dir.path(),
        "labels_phase.csv",
        "time;phase;side\n0;0;L\n0.01;1;R\n",
    );
    read_standard(&p, FileKind::Phase, Tolerance::default()).unwrap();
}

#[test]
fn maps_other_labs_angles_by_axis_and_unit() {
    let dir = tmp();
    let p = write(
        dir.path(),
        "trial.csv",
        "timestamp,l_hip_z,l_knee_z,l_ankle_z,r_hip_z,r_knee_z,r_ankle_z,l_hip_y\n0,0.1,0.2,0.3,0.4,0.5,0.6,9\n0.02,0.1,0.2,0.3,0.4,0.5,0.6,9\n",
    );
    let src = AngleSource::sagittal_axis('z', AngleUnit::Radians);
    let f = read_joint_angles(&p, &src, Tolerance::default()).unwrap();
    assert_eq!(f.table.columns, names::JOINT_ANGLE_COLUMNS);
    assert!((f.table.data[0][0] - 0.1f64.to_degrees()).abs() < 1e-12);
    assert!((f.sampling.rate_hz - 50.0).abs() < 1e-9);
    // Degrees declared for a file in radians-sized numbers still pass; a file
    // declared in radians with degree-sized values fails the bound.
    let p = write(dir.path(), "deg.csv", "time,l_hip_z,l_knee_z,l_ankle_z,r_hip_z,r_knee_z,r_ankle_z\n0,40,60,10,40,60,10\n0.02,40,60,10,40,60,10\n");
    let e = read_joint_angles(&p, &src, Tolerance::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("deg.csv:2") && e.contains("rad") && e.contains("l_hip_z"),
        "{e}"
    );
}

#[test]
fn reads_real_eurobench_joint_angles() {
    let Some(data) = shared_data() else { return };
    let e = data.join("eurobench");
    let cases = [
        (
            "rrd_pi_slope/test/input/subject_00_cond_5_run_00_jointAngles.csv",
            'y',
            1000.0,
            4287,
        ),
        (
            "pi_octave_csic/tests/data/input/subject_10_trial_01.csv",
            'z',
            50.0,
            489,
        ),
        ("pi_ctag/testdata/input/jointAngles.csv", 'y', 50.0, 610),
    ];
    for (f, axis, rate, n) in cases {
        let s = read_joint_angles(
            &e.join(f),
            &AngleSource::sagittal_axis(axis, AngleUnit::Degrees),
            Tolerance::default(),
        )
        .unwrap();
        assert!(
            (s.sampling.rate_hz - rate).abs() < 1e-3 && s.sampling.samples == n,
            "{f}: {:?}",
            s.sampling
        );
    }
}

#[test]
fn explicit_angle_map_for_named_columns() {
    let dir = tmp();
    let p = write(
        dir.path(),
        "ik.csv",
        "time,hip_flexion_l,knee_angle_l,ankle_angle_l,hip_flexion_r,knee_angle_r,ankle_angle_r\n0,30,5,-3,-10,8,2\n0.5,31,6,-2,-9,9,3\n",
    );
    let src = AngleSource::default()
        .with_map("l_hip_y=hip_flexion_l, l_knee_y=knee_angle_l,l_ankle_y=ankle_angle_l,r_hip_y=hip_flexion_r,r_knee_y=knee_angle_r,r_ankle_y=ankle_angle_r")
        .unwrap();
    let f = read_joint_angles(&p, &src, Tolerance::default()).unwrap();
    assert_eq!(f.table.column("r_hip_y").unwrap(), &[-10.0, -9.0]);
    let e = AngleSource::default()
        .with_map("hip=hip_flexion_l")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`hip`") && e.contains("l_hip_y"), "{e}");
}
