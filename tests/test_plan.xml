<?xml version="1.0" encoding="UTF-8"?>
<!-- The EUROBENCH docker test plan of exobench's own PIs: each test runs
     ./run_<pi> with the input folder at /in and compares /out with the
     expected folder. tests/suite/containers.rs executes it without Docker
     (same commands, same folders). -->
<test_plan>
<test pi_name="./run_pi_phase_accuracy"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_phase_confusion"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_phase_rmse"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_phase_over_time"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_monotonicity"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_transition_torque_jerk"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_interaction_force"
      parameters="/in/subject_01_cond_02_run_01_phase.csv /in/subject_01_cond_02_run_01_jointTorques.csv /in/subject_01_cond_02_run_01_wrench_l_thigh.csv /in/subject_01_cond_02_run_01_wrench_l_shin.csv /in/subject_01_cond_02_run_01_wrench_r_thigh.csv /in/subject_01_cond_02_run_01_wrench_r_shin.csv /out"
      input_folder="tests/data/trial_pi_small/input"
      output_folder="tests/data/trial_pi_small/expected"/>
<test pi_name="./run_pi_gait_phase_duration"
      parameters="/in/subject_01_cond_01_run_01_gaitEvents.yaml /out"
      input_folder="tests/data/gait_pis/input"
      output_folder="tests/data/gait_pis/expected"/>
<test pi_name="./run_pi_cadence"
      parameters="/in/subject_01_cond_01_run_01_gaitEvents.yaml /out"
      input_folder="tests/data/gait_pis/input"
      output_folder="tests/data/gait_pis/expected"/>
<test pi_name="./run_pi_stride_time"
      parameters="/in/subject_01_cond_01_run_01_gaitEvents.yaml /out"
      input_folder="tests/data/gait_pis/input"
      output_folder="tests/data/gait_pis/expected"/>
</test_plan>
