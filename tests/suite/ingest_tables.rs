//! Ingestion of table sources: OpenSim files, other labs' EUROBENCH CSV,
//! device CSV exports.

use std::path::PathBuf;

use exobench::format::{read_csv, GaitEvents, TimeColumn};
use exobench::ingest::{ingest_tables, Source};
use exobench::read::table_source::read_table;

use super::common::{ingest_opts as opts, shared_data, tmp, write};

fn testbed(name: &str) -> Source {
    Source::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("testbeds")
            .join(name),
    )
    .unwrap()
}

#[test]
fn opensim_angles_and_force_plate_events() {
    let Some(data) = shared_data() else { return };
    let d = data.join("opensim/Pipelines/Gait10dof18musc");
    let ik = d.join("OutputReference/IK/subject01_walk_IK.mot");
    let grf = d.join("ExperimentalData/subject01_walk_grf.mot");
    let id = d.join("OutputReference/ID/Results/subject01_walk_ID.sto");
    let out = tmp();
    let r = ingest_tables(
        &[ik.clone(), id.clone(), grf.clone()],
        &testbed("opensim_gait10dof18musc.yaml"),
        &opts(out.path()),
    )
    .unwrap();
    assert_eq!(r.runs, vec!["cond_subject01-walk_run_01"]);
    // Angles: at the grid points that are IK samples (every 50 ms), the IK values; the knee flipped.
    let src = read_table(&ik).unwrap().csv.table;
    let got = read_csv(
        &out.path()
            .join("cond_subject01-walk_run_01_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table;
    for (gi, &t) in got.time.iter().enumerate().step_by(5) {
        let si = src.time.iter().position(|x| (x - t).abs() < 1e-6).unwrap();
        assert!(
            (got.column("l_hip_y").unwrap()[gi] - src.column("hip_flexion_l").unwrap()[si]).abs()
                < 1e-6
        );
        assert!(
            (got.column("r_knee_y").unwrap()[gi] + src.column("knee_angle_r").unwrap()[si]).abs()
                < 1e-6
        );
    }
    // Joint moments from inverse dynamics, hips and knees, the knee flipped
    // like its angle; no commanded torque columns.
    let src = read_table(&id).unwrap().csv.table;
    let got = read_csv(
        &out.path()
            .join("cond_subject01-walk_run_01_jointTorques.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table;
    assert_eq!(got.columns, ["l_hip_y", "l_knee_y", "r_hip_y", "r_knee_y"]);
    let mut checked = 0;
    for (gi, &t) in got.time.iter().enumerate() {
        let Some(si) = src.time.iter().position(|x| (x - t).abs() < 1e-5) else {
            continue;
        };
        checked += 1;
        let near = |a: f64, b: f64| (a - b).abs() < 1e-3 * (1.0 + b.abs());
        assert!(near(
            got.column("l_hip_y").unwrap()[gi],
            src.column("hip_flexion_l_moment").unwrap()[si]
        ));
        assert!(near(
            got.column("r_knee_y").unwrap()[gi],
            -src.column("knee_angle_r_moment").unwrap()[si]
        ));
    }
    assert!(checked > 20, "{checked} grid points on ID samples");
    // Events agree with the force plates' own 600 Hz contact (20 N) within one 100 Hz step.
    let plates = read_table(&grf).unwrap().csv.table;
    let events_of = |col: &str| {
        let (t, v) = (&plates.time, plates.column(col).unwrap());
        let (mut hs, mut to) = (vec![], vec![]);
        for i in 1..t.len() {
            match (v[i - 1] > 20.0, v[i] > 20.0) {
                (false, true) => hs.push(t[i]),
                (true, false) => to.push(t[i]),
                _ => {}
            }
        }
        (hs, to)
    };
    let (ev, _) = GaitEvents::read(
        &out.path()
            .join("cond_subject01-walk_run_01_gaitEvents.yaml"),
        None,
    )
    .unwrap();
    for (col, hs, to) in [
        ("1_ground_force_vy", &ev.l_heel_strike, &ev.l_toe_off),
        ("ground_force_vy", &ev.r_heel_strike, &ev.r_toe_off),
    ] {
        let (whs, wto) = events_of(col);
        assert_eq!((hs.len(), to.len()), (whs.len(), wto.len()), "{col}");
        for (a, b) in hs.iter().zip(&whs).chain(to.iter().zip(&wto)) {
            assert!((a - b).abs() <= 0.0101, "{col}: {a} vs {b}");
        }
    }
    let phase = read_csv(
        &out.path().join("cond_subject01-walk_run_01_phase.csv"),
        TimeColumn::Required,
    )
    .unwrap();
    assert!(phase
        .table
        .column("phase")
        .unwrap()
        .iter()
        .any(|p| *p == -1.0));
}

#[test]
fn eurobench_angles_normalize_and_keep_their_values() {
    let Some(data) = shared_data() else { return };
    let e = data.join("eurobench");
    for (tb, files, stem) in [
        (
            "eurobench_sagittal_y.yaml",
            vec![
                e.join("rrd_pi_slope/test/input/subject_00_cond_5_run_00_jointAngles.csv"),
                e.join("rrd_pi_slope/test/input/subject_00_cond_5_run_00_gaitEvents.yaml"),
            ],
            "subject_00_cond_5_run_00",
        ),
        (
            "eurobench_sagittal_z.yaml",
            vec![e.join("pi_octave_csic/tests/data/input/subject_10_trial_01.csv")],
            "subject_10",
        ),
    ] {
        let out = tmp();
        ingest_tables(&files, &testbed(tb), &opts(out.path())).unwrap();
        let src = read_table(&files[0]).unwrap().csv.table;
        let got = read_csv(
            &out.path().join(format!("{stem}_jointAngles.csv")),
            TimeColumn::Required,
        )
        .unwrap();
        assert_eq!(got.separator, ';');
        let axis = if tb.contains("_y") { "y" } else { "z" };
        for (gi, &t) in got.table.time.iter().enumerate().step_by(7) {
            let Some(si) = src.time.iter().position(|x| (x - t).abs() < 1e-9) else {
                continue;
            };
            for j in ["l_hip", "r_knee", "l_ankle"] {
                let (a, b) = (
                    got.table.column(&format!("{j}_y")).unwrap()[gi],
                    src.column(&format!("{j}_{axis}")).unwrap()[si],
                );
                assert!((a - b).abs() < 1e-6, "{tb} {j} at {t}: {a} vs {b}");
            }
        }
        if tb.contains("_y") {
            let (ev, _) =
                GaitEvents::read(&out.path().join(format!("{stem}_gaitEvents.yaml")), None)
                    .unwrap();
            let (orig, _) = GaitEvents::read(&files[1], None).unwrap();
            assert_eq!(ev, orig, "the events are the file's own, in block lists");
        }
    }
}

#[test]
fn device_csv_exports_and_unit_checks() {
    let dir = tmp();
    // A Simulink logger's wide table: time in ms, angles in rad, extra columns.
    let mut text = String::from("t_ms,HipL,KneeL,AnkL,HipR,KneeR,AnkR,Battery\n");
    for i in 0..300 {
        let x = i as f64 * 0.01;
        text.push_str(&format!(
            "{},{},{},{},{},{},{},24.1\n",
            i * 10,
            0.1 * x.sin(),
            0.2,
            0.3,
            0.4,
            0.5,
            -0.1
        ));
    }
    write(dir.path(), "subject_07_cond_02_run_01_export.csv", &text);
    let tb = r#"name: simulink_logger
description: A device's one-table CSV export
ingest:
  rate_hz: 100
  tables:
    - file: "*_export.csv"
      unit: rad
      time_unit: ms
      time_column: t_ms
      columns: { HipL: jointAngles.l_hip_y, KneeL: jointAngles.l_knee_y, AnkL: jointAngles.l_ankle_y, HipR: jointAngles.r_hip_y, KneeR: jointAngles.r_knee_y, AnkR: -jointAngles.r_ankle_y }
"#;
    let csv = dir.path().join("subject_07_cond_02_run_01_export.csv");
    let tbp = write(dir.path(), "logger.yaml", tb);
    let out = tmp();
    let r = ingest_tables(
        std::slice::from_ref(&csv),
        &Source::load(&tbp).unwrap(),
        &opts(out.path()),
    )
    .unwrap();
    assert_eq!(r.runs, vec!["subject_07_cond_02_run_01"]);
    let t = read_csv(
        &out.path().join("subject_07_cond_02_run_01_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table;
    assert_eq!(t.len(), 300);
    assert!((t.time[299] - 2.99).abs() < 1e-9, "ms → s");
    assert!((t.column("l_knee_y").unwrap()[10] - 0.2f64.to_degrees()).abs() < 1e-9);
    assert!(
        (t.column("r_ankle_y").unwrap()[10] - 0.1f64.to_degrees()).abs() < 1e-9,
        "sign flipped"
    );
    // A column the map names but the file lacks.
    let tbp2 = write(
        dir.path(),
        "logger2.yaml",
        &tb.replace("KneeL:", "KneeLeft:"),
    );
    let e = ingest_tables(
        std::slice::from_ref(&csv),
        &Source::load(&tbp2).unwrap(),
        &opts(out.path()),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("KneeLeft") && e.contains("export.csv"), "{e}");
    // An OpenSim file in degrees mapped as radians: a wrong unit guess is an error.
    let mot = write(dir.path(), "trial_IK.mot", "Coordinates\nversion=1\ninDegrees=yes\nendheader\ntime\thip_flexion_l\n0\t10\n0.5\t11\n1\t12\n1.5\t13\n");
    let tbp3 = write(dir.path(), "os.yaml", "name: x\ndescription: y\ningest:\n  rate_hz: 10\n  tables:\n    - file: \"*_IK.mot\"\n      unit: rad\n      columns: { hip_flexion_l: jointAngles.l_hip_y }\n");
    let e = ingest_tables(&[mot], &Source::load(&tbp3).unwrap(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("trial_IK.mot") && e.contains("inDegrees"), "{e}");
}

#[test]
fn c3d_angles_and_events() {
    let Some(data) = shared_data() else { return };
    let f = data.join("c3d/tests/c3d_org_samples/sample_03/gait-pig.c3d");
    let out = tmp();
    let r = ingest_tables(
        std::slice::from_ref(&f),
        &testbed("c3d_plugin_gait.yaml"),
        &opts(out.path()),
    )
    .unwrap();
    assert_eq!(r.runs, vec!["cond_gait-pig_run_01"]);
    // c3dio, an independent reader, as the reference.
    let c3d = c3dio::C3d::load_path(f.clone()).unwrap();
    let pts = &c3d.points;
    let col = pts
        .labels
        .iter()
        .position(|l| l.ends_with("RKneeAngles"))
        .unwrap();
    let valid: Vec<usize> = (0..pts.points.rows())
        .filter(|&i| pts.points.get(i, col).unwrap().residual >= 0.0)
        .collect();
    // The model's angles end at frame 113: the 28 frames after it are
    // invalid (residual -1, coordinates 0), so they give no samples.
    assert_eq!(
        (pts.points.rows(), valid.len(), valid[valid.len() - 1]),
        (142, 114, 113)
    );
    let t = read_csv(
        &out.path().join("cond_gait-pig_run_01_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table;
    assert!(
        (t.time[t.len() - 1] - 113.0 / 50.0).abs() < 1e-9,
        "2.26 s of valid 50 Hz frames, not the 2.82 s of the file"
    );
    for (gi, &time) in t.time.iter().enumerate().step_by(2) {
        let frame = (time * 50.0).round() as usize;
        let want = f64::from(pts.points.get(frame, col).unwrap().point[0]);
        // c3dio scales the stored integers in f32: agreement to its precision.
        let got = t.column("r_knee_y").unwrap()[gi];
        assert!(
            (got - want).abs() <= 1e-6 * want.abs().max(1.0),
            "frame {frame}: {got} vs {want}"
        );
    }
    let (ev, _) = GaitEvents::read(
        &out.path().join("cond_gait-pig_run_01_gaitEvents.yaml"),
        None,
    )
    .unwrap();
    // The file's events inside the valid span (2.48 s lies after it).
    assert_eq!(ev.l_heel_strike, vec![0.57, 1.52]);
    assert_eq!(ev.r_heel_strike, vec![1.03625, 2.0]);
    assert_eq!(
        c3d.events.len(),
        9,
        "every labelled event kept but none invented"
    );
}
