# Bitcraze Crazyflie 2.x nano quadrotor. Units SI, body frame FLU, X rotor layout.
#
# Sources:
#  - mass 0.027 kg, inertia diag(1.4e-5, 1.4e-5, 2.17e-5) kg m^2, arm length 0.0397 m,
#    kf = 3.16e-10 N/rpm^2, km = 7.94e-12 N m/rpm^2, thrust-to-weight 2.25, drag coefficients
#    9.1785e-7 (xy) and 10.311e-7 (z) N s/m per rpm: the cf2x model of gym-pybullet-drones
#    (J. Panerati et al., IROS 2021), itself from J. Förster, "System identification of the
#    Crazyflie 2.0 nano quadrocopter", ETH Zurich, 2015.
#  - Converted here to rad/s: kT = 3.16e-10 * (60/2pi)^2 = 2.88e-8 N/(rad/s)^2,
#    kM = 7.94e-12 * (60/2pi)^2 = 7.24e-10 N m/(rad/s)^2; hover speed 1516 rad/s,
#    max = sqrt(2.25) * 1516 = 2274 rad/s; linear drag evaluated at the hover rotor speed
#    (coefficient * 4 rotors * 14 480 rpm): 0.053 N s/m (xy), 0.060 N s/m (z).
#  - motor_time_constant 0.02 s: ASSUMED (coreless brushed motors; literature 10-50 ms).
#  - limits: ASSUMED conservative values for a 27 g vehicle with the drag above (top speed at
#    30 deg tilt is m g tan(30)/0.053 = 2.9 m/s).
name: crazyflie
description: Bitcraze Crazyflie 2.x
mass_kg: 0.027
inertia_kg_m2: [1.4e-5, 1.4e-5, 2.17e-5]
arm_length_m: 0.0397
thrust_coeff: 2.88e-8
torque_coeff: 7.24e-10
rotor_speed_min_rad_s: 200.0
rotor_speed_max_rad_s: 2274.0
motor_time_constant_s: 0.02
drag_coeff_xy: 0.053
drag_coeff_z: 0.060
limits:
  max_speed_m_s: 2.3
  cruise_speed_m_s: 1.5
  max_climb_m_s: 1.0
  max_descent_m_s: 0.8
  max_accel_m_s2: 2.0
  max_tilt_deg: 30.0
  max_body_rate_rad_s: 6.0
# Tuning as for ardrone2 (bandwidth separation ~3x, rate loop below 1/tau = 50 rad/s); the
# smaller vehicle tolerates a faster rate loop. Checked on tests/control and tests/sim.
gains:
  pos_kp_xy: 1.0
  pos_kp_z: 1.2
  vel_kp_xy: 3.5
  vel_ki_xy: 1.5
  vel_kd_xy: 0.05
  vel_kp_z: 4.0
  vel_ki_z: 1.0
  vel_kd_z: 0.0
  vel_i_limit_m_s2: 2.0
  att_kp_xy: 8.0
  att_kp_z: 2.5
  rate_kp_xy: 25.0
  rate_ki_xy: 5.0
  rate_kd_xy: 0.02
  rate_kp_z: 10.0
  rate_ki_z: 1.0
  rate_kd_z: 0.0
  rate_i_limit_rad_s2: 10.0
  d_filter_hz: 25.0
