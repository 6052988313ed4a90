# The Wearable Walker lower-limb exoskeleton (PERCRO, Scuola Superiore Sant'Anna),
# as used in EXOSMOOTH. Sagittal plane only.
#
# 7 links: two feet, two shanks, two thighs and the pelvis frame; 8 joints:
# ankle, knee and hip on each side plus the two foot-ground contacts that root
# the chain in the LGF (left foot grounded) and RGF (right foot grounded)
# models. Hip and knee flexion are actuated, the ankle is passive.
#
# Lengths a1..a4 and masses m1..m4 are the published figures. Our reading of
# which link each is: a1/m1 the foot (sole to ankle axis), a2/m2 the shank
# (ankle to knee), a3/m3 the thigh (knee to hip), a4/m4 the pelvis frame (hip
# axis up to the back-pack attachment). Centres of mass lie on the line
# between a link's joints at `com_fraction` of its length from the proximal
# joint of the chain rooted at the foot (ankle for the shank, knee for the
# thigh, hip for the pelvis, ankle for the foot); the published figures give
# no finer placement, so mid-length is used. Link inertia about the centre of
# mass: slender rod, m L^2 / 12.
name: wearable_walker
description: Wearable Walker, 6 sagittal joints (hips and knees actuated), 100 Hz logs
links:
  foot:   { length_mm: 95,  mass_kg: 0.2, com_fraction: 0.5 }   # a1, m1
  shank:  { length_mm: 402, mass_kg: 2.9, com_fraction: 0.5 }   # a2, m2
  thigh:  { length_mm: 407, mass_kg: 4.1, com_fraction: 0.5 }   # a3, m3
  pelvis: { length_mm: 474, mass_kg: 1.2, com_fraction: 0.5 }   # a4, m4
# Ranges of motion (deg): flexion positive for hip and knee, dorsiflexion for the ankle.
joints:
  hip:   { min_deg: -30, max_deg: 125, actuated: true }
  knee:  { min_deg: -5,  max_deg: 125, actuated: true }
  ankle: { min_deg: -70, max_deg: 70,  actuated: false }
actuation:
  transmission_ratio: 73.3
  # Rotor inertia seen at the motor shaft; reflected at the joint times ratio^2.
  rotor_inertia_kgm2: 0.000004
  torque_limit_nm: 40.0
  torque_rate_limit_nm_per_s: 6000.0
insoles:
  # 4 force-sensing resistors per sole, in this order.
  sensors: [heel, met1, met5, toe]
  # Contact when the sole's total force rises above `contact_on_n`, released
  # below `contact_off_n` (hysteresis).
  contact_on_n: 40.0
  contact_off_n: 20.0
  max_force_n: 1200.0
cuffs:
  load_cells_per_cuff: 4
  # Cuff position along its segment, fraction of the segment from the proximal
  # joint (hip for the thigh cuff, knee for the shin cuff).
  thigh_position: 0.55
  shin_position: 0.45
rates:
  log_hz: 100
  control_hz: 100
network:
  # The real device's address in the lab; set it there. Loopback by default,
  # so nothing is ever sent elsewhere by accident.
  device: 127.0.0.1:50010
  local: 127.0.0.1:50011
  watchdog_ms: 50
