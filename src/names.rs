//! EUROBENCH column names, file types, event keys and PI names: the one
//! place they are spelled. Code elsewhere refers to these constants.
//!
//! Axis and sign convention of the standardized files: angles are sagittal
//! rotations about the medio-lateral axis, which EUROBENCH calls `y` in
//! `jointAngles.csv`; flexion is positive for hip and knee, dorsiflexion is
//! positive for the ankle, all in degrees, zero in upright standing.

/// The time column of every standardized CSV file, in seconds.
pub const TIME: &str = "time";
/// Names a tolerant reader accepts for the time column (compared case-insensitively).
pub const TIME_ALIASES: [&str; 3] = ["time", "timestamp", "time_stamp"];

/// Body sides, in file order.
pub const SIDES: [&str; 2] = ["l", "r"];
/// Sagittal joints of one leg, in file order.
pub const JOINTS: [&str; 3] = ["hip", "knee", "ankle"];
/// Actuated joints of the Wearable Walker, in file order.
pub const ACTUATED_JOINTS: [&str; 4] = ["l_hip", "l_knee", "r_hip", "r_knee"];

/// `jointAngles.csv` columns written by exobench (sagittal, degrees).
pub const JOINT_ANGLE_COLUMNS: [&str; 6] = [
    "l_hip_y",
    "l_knee_y",
    "l_ankle_y",
    "r_hip_y",
    "r_knee_y",
    "r_ankle_y",
];
/// `jointTorques.csv` columns: measured torque per actuated joint (required), then the commanded torque (optional: a lab's inverse dynamics has none), N.m.
pub const JOINT_TORQUE_COLUMNS: [&str; 8] = [
    "l_hip_y",
    "l_knee_y",
    "r_hip_y",
    "r_knee_y",
    "l_hip_y_cmd",
    "l_knee_y_cmd",
    "r_hip_y_cmd",
    "r_knee_y_cmd",
];
/// `insoles.csv` columns: 4 FSRs per sole (heel, first and fifth metatarsal head, toe), N.
pub const INSOLE_COLUMNS: [&str; 8] = [
    "l_heel", "l_met1", "l_met5", "l_toe", "r_heel", "r_met1", "r_met5", "r_toe",
];
/// EUROBENCH wrench columns (N, N.m).
pub const WRENCH_COLUMNS: [&str; 6] = [
    "force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z",
];
/// The cuffs whose interaction wrench the Wearable Walker measures.
pub const CUFFS: [&str; 4] = ["l_thigh", "l_shin", "r_thigh", "r_shin"];
/// `phase.csv`: ground-truth phase φ from the insoles (−1 left single stance,
/// 0 double stance, +1 right single stance).
pub const PHASE: &str = "phase";
/// `phase.csv`: estimated phase φ̂, optional.
pub const PHASE_ESTIMATE: &str = "phase_estimate";
/// `phase.csv` columns in file order (the estimate may be absent).
pub const PHASE_COLUMNS: [&str; 2] = [PHASE, PHASE_ESTIMATE];

/// File type `jointAngles`.
pub const TYPE_JOINT_ANGLES: &str = "jointAngles";
/// File type `jointTorques`.
pub const TYPE_JOINT_TORQUES: &str = "jointTorques";
/// File type `insoles`.
pub const TYPE_INSOLES: &str = "insoles";
/// File type prefix `wrench` (`wrench_<cuff>`).
pub const TYPE_WRENCH: &str = "wrench";
/// File type `phase`.
pub const TYPE_PHASE: &str = "phase";
/// File type `gaitEvents`.
pub const TYPE_GAIT_EVENTS: &str = "gaitEvents";
/// File type `info` (`subject_XX_info.yaml`).
pub const TYPE_SUBJECT_INFO: &str = "info";
/// File type `condition` (`condition_YY.yaml`).
pub const TYPE_CONDITION: &str = "condition";

/// Gait event key: left heel strike.
pub const L_HEEL_STRIKE: &str = "l_heel_strike";
/// Gait event key: left toe off.
pub const L_TOE_OFF: &str = "l_toe_off";
/// Gait event key: right heel strike.
pub const R_HEEL_STRIKE: &str = "r_heel_strike";
/// Gait event key: right toe off.
pub const R_TOE_OFF: &str = "r_toe_off";
/// Gait event keys in file order.
pub const EVENT_KEYS: [&str; 4] = [L_HEEL_STRIKE, L_TOE_OFF, R_HEEL_STRIKE, R_TOE_OFF];

/// Subject info keys (EUROBENCH `subject_XX_info.yaml`).
pub mod subject {
    /// Subject identifier.
    pub const ID: &str = "subject_ID";
    /// Age in years.
    pub const AGE: &str = "subject_age";
    /// Gender.
    pub const GENDER: &str = "subject_gender";
    /// Height in m.
    pub const HEIGHT: &str = "subject_height";
    /// Body mass in kg.
    pub const MASS: &str = "subject_mass";
    /// Leg length (greater trochanter to floor) in m.
    pub const LEG_LENGTH: &str = "subject_leg_length";
}

/// Condition keys (`condition_YY.yaml`).
pub mod condition {
    /// Controller under test: `none`, `fsm`, `sfsm` or `blend`.
    pub const CONTROLLER: &str = "controller";
    /// Walking speed in km/h; absent for free-speed overground walking.
    pub const SPEED_KMH: &str = "speed_kmh";
    /// `treadmill` or `overground`.
    pub const TERRAIN: &str = "terrain";
    /// Protocol identifier (file stem under `protocols/`).
    pub const PROTOCOL_ID: &str = "protocol_id";
    /// Protocol version.
    pub const PROTOCOL_VERSION: &str = "protocol_version";

    /// A controller's name for a reader: the reference's (`FSM`, `sFSM`,
    /// `Blend`, `no assistance`) for exobench's ids, any other lab's id as
    /// it is.
    pub fn controller_label(id: &str) -> &str {
        match id {
            "fsm" => "FSM",
            "sfsm" => "sFSM",
            "blend" => "Blend",
            "none" => "no assistance",
            other => other,
        }
    }
}

/// PI names (EUROBENCH `run_pi` names and output file stems).
pub mod pi {
    /// Gait phase durations, % of the gait cycle.
    pub const GAIT_PHASE_DURATION: &str = "pi_gait_phase_duration";
    /// Cadence, steps per minute.
    pub const CADENCE: &str = "pi_cadence";
    /// Stride times per side, s.
    pub const STRIDE_TIME: &str = "pi_stride_time";
    /// Every EUROBENCH gait PI (from gait events; the `pi` command).
    pub const ALL: [&str; 3] = [GAIT_PHASE_DURATION, CADENCE, STRIDE_TIME];

    /// Phase accuracy of φ̂ against the insoles' φ, % overall and per class.
    pub const PHASE_ACCURACY: &str = "pi_phase_accuracy";
    /// Confusion matrix of the phase classes (rows truth, columns estimate).
    pub const PHASE_CONFUSION: &str = "pi_phase_confusion";
    /// Root mean square error of φ̂.
    pub const PHASE_RMSE: &str = "pi_phase_rmse";
    /// Windowed (last seconds) and cumulative accuracy and RMSE over time.
    pub const PHASE_OVER_TIME: &str = "pi_phase_over_time";
    /// RMSE of φ̂ against itself sorted, around each double stance.
    pub const MONOTONICITY: &str = "pi_monotonicity";
    /// Commanded torque rate around phase transitions, per actuated joint.
    pub const TRANSITION_TORQUE_JERK: &str = "pi_transition_torque_jerk";
    /// Cuff interaction force, per cuff.
    pub const INTERACTION_FORCE: &str = "pi_interaction_force";
    /// Every PI scored from a trial's samples (the scoring engine).
    pub const TRIAL: [&str; 7] = [
        PHASE_ACCURACY,
        PHASE_CONFUSION,
        PHASE_RMSE,
        PHASE_OVER_TIME,
        MONOTONICITY,
        TRANSITION_TORQUE_JERK,
        INTERACTION_FORCE,
    ];

    /// Phase classes as labels, φ = −1, 0, +1.
    pub const PHASE_CLASSES: [&str; 3] = ["left_single", "double", "right_single"];
    /// Labels of `pi_phase_accuracy`.
    pub const PHASE_ACCURACY_LABELS: [&str; 4] = ["all", "left_single", "double", "right_single"];
    /// Column labels of `pi_phase_over_time`.
    pub const PHASE_OVER_TIME_LABELS: [&str; 5] = [
        "time",
        "window_accuracy",
        "window_rmse",
        "cumulative_accuracy",
        "cumulative_rmse",
    ];
    /// `pi_transition_torque_jerk`: RMS torque rate around transitions, N.m/s.
    pub const TRANSITION_RMS_RATE: &str = "transition_rms_rate";
    /// `pi_transition_torque_jerk`: peak torque rate around transitions, N.m/s.
    pub const TRANSITION_PEAK_RATE: &str = "transition_peak_rate";
    /// `pi_transition_torque_jerk`: largest torque step between ticks, N.m.
    pub const MAX_STEP: &str = "max_step";
    /// `pi_transition_torque_jerk`: RMS torque rate over the trial, N.m/s.
    pub const TRIAL_RMS_RATE: &str = "trial_rms_rate";
    /// `pi_transition_torque_jerk`: log dimensionless jerk around transitions.
    pub const TRANSITION_LDLJ: &str = "transition_ldlj";
    /// Column labels of `pi_transition_torque_jerk`.
    pub const TORQUE_JERK_LABELS: [&str; 5] = [
        TRANSITION_RMS_RATE,
        TRANSITION_PEAK_RATE,
        MAX_STEP,
        TRIAL_RMS_RATE,
        TRANSITION_LDLJ,
    ];
    /// `pi_interaction_force`: RMS force over the trial, N.
    pub const FORCE_RMS: &str = "rms";
    /// `pi_interaction_force`: RMS force around transitions, N.
    pub const FORCE_RMS_TRANSITION: &str = "rms_transition";
    /// Column labels of `pi_interaction_force`.
    pub const INTERACTION_FORCE_LABELS: [&str; 7] = [
        FORCE_RMS,
        "peak",
        "mean_abs",
        "rms_left_single",
        "rms_double",
        "rms_right_single",
        FORCE_RMS_TRANSITION,
    ];

    /// Labels of `pi_gait_phase_duration`, as upstream writes them.
    pub const GAIT_PHASE_LABELS: [&str; 10] = [
        "left stance",
        "left swing",
        "right stance",
        "right swing",
        "left double_support1",
        "left double_support2",
        "left single_support",
        "right double_support1",
        "right double_support2",
        "right single_support",
    ];
    /// Labels of `pi_stride_time`.
    pub const STRIDE_TIME_LABELS: [&str; 2] = ["left", "right"];
}

/// Topics of exobench's session recordings (MCAP, ROS 2 messages), the same
/// as the ROS 2 fixtures'.
pub mod topic {
    /// `sensor_msgs/JointState`: angles (rad), velocities (rad/s), measured torques (N.m; 0 for passive ankles).
    pub const JOINT_STATES: &str = "/joint_states";
    /// `sensor_msgs/JointState`, effort only: commanded torques of hips and knees, N.m.
    pub const TORQUE_COMMAND: &str = "/exo/torque_command";
    /// `std_msgs/Float64MultiArray`: the 4 FSR readings of the left sole, N.
    pub const INSOLE_LEFT: &str = "/insole/left";
    /// `std_msgs/Float64MultiArray`: the 4 FSR readings of the right sole, N.
    pub const INSOLE_RIGHT: &str = "/insole/right";
    /// `geometry_msgs/WrenchStamped` per cuff: `/cuff/<cuff>`.
    pub const CUFF_PREFIX: &str = "/cuff/";
    /// `std_msgs/Float64MultiArray`: [φ from the insoles, φ̂ from the estimator].
    pub const PHASE: &str = "/exo/phase";
    /// `std_msgs/Float64MultiArray`: [LGF weight, refused mask, saturated
    /// mask, device status, host time s, device time s, frame sequence
    /// number, mode (0 off, 1 torque, 2 onboard), 1 if the frame was new at the tick,
    /// how late the tick started s, the tick's work s].
    pub const CONTROLLER_STATE: &str = "/exo/controller_state";
    /// The link's safety events (written only at ticks where they change).
    pub const SAFETY: &str = "/exo/safety";
    /// JSON, live stream only: the live scores and the controller's state.
    pub const LIVE_SCORES: &str = "/exo/live_scores";
    /// Joint names in `/joint_states`.
    pub const JOINT_NAMES: [&str; 6] = ["l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"];
}

/// Metadata keys of session recordings (MCAP `exobench_session` metadata).
pub mod meta {
    /// Subject id (two digits).
    pub const SUBJECT: &str = "subject";
    /// Condition id (two digits).
    pub const CONDITION: &str = "condition";
    /// The protocol's trial id.
    pub const TRIAL: &str = "trial";
    /// Controller kind: none, fsm, sfsm, blend.
    pub const CONTROLLER: &str = "controller";
    /// The controller's parameters, JSON.
    pub const CONTROLLER_PARAMS: &str = "controller_params";
    /// Control period, s.
    pub const PERIOD: &str = "control_period_s";
    /// The model file that gave φ̂, if any.
    pub const MODEL: &str = "model";
    /// Where the frames came from: `udp:<addr>`, `sim`, `replay:<file>`.
    pub const DEVICE: &str = "device";
    /// The device testbed's name.
    pub const TESTBED: &str = "testbed";
    /// What opening the device set up (a drive's own limits, each
    /// opt-out), one line each.
    pub const DEVICE_NOTES: &str = "device_notes";
    /// Given when the session ran on a bench (`--bench`): which channels
    /// a replay filled.
    pub const BENCH: &str = "bench";
    /// `true` when the device applied torque only once its frames said
    /// armed, as a replay must then hold.
    pub const HOLDS_UNTIL_ARMED: &str = "holds_until_armed";
}

/// Keys of EUROBENCH PI files.
pub mod pi_file {
    /// The PI's EUROBENCH type.
    pub const TYPE: &str = "type";
    /// The value(s).
    pub const VALUE: &str = "value";
    /// Labels of a vector's values, or of a `vector_of_*`'s entries.
    pub const LABEL: &str = "label";
    /// Row labels of a matrix.
    pub const ROW_LABEL: &str = "row_label";
    /// Column labels of a matrix.
    pub const COL_LABEL: &str = "col_label";
    /// A misspelling of `row_label` found in upstream outputs, read as it.
    pub const RAW_LABEL: &str = "raw_label";
}

/// The name grammar: every name that becomes part of an output path (an
/// identifier from a file name or a recording's metadata, a protocol id, a
/// submission's folder) is checked against it, so no name can climb out of
/// an output folder or share another's.
pub mod grammar {
    /// Longest identifier or word.
    pub const MAX_LEN: usize = 64;

    fn check(s: &str, what: &str, ok: impl Fn(char) -> bool) -> Result<(), String> {
        if s.is_empty() {
            return Err(format!("empty {what}"));
        }
        if s.len() > MAX_LEN {
            return Err(format!("{what} longer than {MAX_LEN} characters"));
        }
        if let Some(c) = s.chars().find(|c| !ok(*c)) {
            return Err(format!(
                "{what} `{}` has `{}`",
                s.escape_debug(),
                c.escape_debug()
            ));
        }
        Ok(())
    }

    /// A EUROBENCH identifier (subject, condition, run: `01`, `calib`):
    /// ASCII letters, digits and `-`.
    pub fn id(s: &str) -> Result<(), String> {
        check(s, "identifier", |c| c.is_ascii_alphanumeric() || c == '-')
    }

    /// A file type (`jointAngles`, `wrench_l_thigh`): ASCII letters,
    /// digits and `_`.
    pub fn kind(s: &str) -> Result<(), String> {
        check(s, "file type", |c| c.is_ascii_alphanumeric() || c == '_')
    }

    /// A word that names a folder or a file part (a protocol id or
    /// version, a submission's folder): ASCII letters, digits, `-`, `_`
    /// and `.`, not starting with `.`.
    pub fn word(s: &str) -> Result<(), String> {
        check(s, "name", |c| {
            c.is_ascii_alphanumeric() || "-_.".contains(c)
        })?;
        if s.starts_with('.') {
            return Err(format!("name `{s}` starts with `.`"));
        }
        Ok(())
    }
}
