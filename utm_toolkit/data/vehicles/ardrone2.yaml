# Parrot AR.Drone 2.0, the vehicle the paper flew in Gazebo (Pötter Neto et al.).
# Units: SI. Body frame FLU (x forward, y left, z up); rotors in an X layout, see dynamics/quad.py.
#
# Sources and status of each value (be honest about what is measured and what is assumed):
#  - mass 0.42 kg: Parrot's AR.Drone 2.0 specification, 420 g with the indoor hull
#    (380 g with the outdoor hull).
#  - inertia: order of magnitude of published grey-box identifications of the AR.Drone 2.0
#    (e.g. Q. Li, "Grey-box system identification of a quadrotor unmanned aerial vehicle",
#    MSc thesis, TU Delft, 2014, ~2-3e-3 kg m^2 in roll/pitch, ~5e-3 kg m^2 in yaw). Approximate.
#  - arm length 0.18 m: half the ~0.36 m motor-to-motor diagonal of the frame (measured on
#    the published drawings). Approximate.
#  - thrust_coeff: ASSUMED, chosen so the hover propeller speed is ~350 rad/s (the motors
#    run near 28 000 rpm through the 8.75:1 gear at hover) -> kT = m g / (4 * 350^2).
#  - torque_coeff: ASSUMED, torque/thrust ratio 0.025 m, typical of small fixed-pitch props.
#  - rotor_speed_max: ASSUMED from a thrust-to-weight ratio of ~1.9 (sqrt(1.9) * 350 rad/s).
#  - motor_time_constant 0.03 s: ASSUMED (geared brushless motors of this size: 20-50 ms).
#  - drag: ASSUMED linear drag sized so that the top speed at the 25 deg tilt limit is ~10.7 m/s,
#    close to the ~11 m/s (40 km/h) top speed Parrot quotes.
#  - max climb 2 m/s, max descent 1.5 m/s, max tilt 25 deg: within the ranges of the AR.Drone
#    firmware settings control:control_vz_max (up to 2000 mm/s) and control:euler_angle_max
#    (up to 0.52 rad).
name: ardrone2
description: Parrot AR.Drone 2.0 (indoor hull), the paper's vehicle
mass_kg: 0.42
inertia_kg_m2: [2.2e-3, 2.9e-3, 5.3e-3]
arm_length_m: 0.18
thrust_coeff: 8.41e-6        # N / (rad/s)^2, per rotor: T_i = kT * Omega_i^2
torque_coeff: 2.10e-7        # N m / (rad/s)^2, per rotor: Q_i = kM * Omega_i^2
rotor_speed_min_rad_s: 60.0  # idle speed while armed
rotor_speed_max_rad_s: 482.0
motor_time_constant_s: 0.03
drag_coeff_xy: 0.18          # N s / m, body x and y, against air-relative velocity
drag_coeff_z: 0.25           # N s / m, body z
limits:
  max_speed_m_s: 8.0         # horizontal speed the follower may command
  cruise_speed_m_s: 5.0      # default cruise speed along the route
  max_climb_m_s: 2.0
  max_descent_m_s: 1.5
  max_accel_m_s2: 2.0        # reference acceleration along the route
  max_tilt_deg: 25.0
  max_body_rate_rad_s: 3.5
# Cascaded PID gains. Tuning (by hand, in this simulator): loop bandwidths chosen from the
# inside out with ~2-3x separation (rate 18 rad/s, below 1/motor_time_constant = 33 rad/s;
# attitude 6; velocity 3.5; position 1), then a sweep of pos_kp 1-1.5, vel_kp 2.5-4,
# vel_ki 0.4-2 scored on gust rejection and 1 m step overshoot: vel_kp 3.5 / vel_ki 1.5 gave
# no overshoot and 20 % less gust error than 2.5 / 0.4 (pos_kp 1.5 with vel_kp 3 overshot 13 %).
# Integral gains are clamped: they remove drag/wind bias, not shape the transient.
gains:
  pos_kp_xy: 1.0     # 1/s: position error (m) -> velocity setpoint (m/s)
  pos_kp_z: 1.2
  vel_kp_xy: 3.5     # 1/s: velocity error -> acceleration (m/s^2)
  vel_ki_xy: 1.5     # 1/s^2
  vel_kd_xy: 0.05    # s (filtered)
  vel_kp_z: 4.0
  vel_ki_z: 1.0
  vel_kd_z: 0.0
  vel_i_limit_m_s2: 2.0
  att_kp_xy: 6.0     # 1/s: attitude error (rad) -> body-rate setpoint (rad/s)
  att_kp_z: 2.0
  rate_kp_xy: 18.0   # 1/s: body-rate error -> angular acceleration (rad/s^2)
  rate_ki_xy: 5.0
  rate_kd_xy: 0.02
  rate_kp_z: 8.0
  rate_ki_z: 1.0
  rate_kd_z: 0.0
  rate_i_limit_rad_s2: 10.0
  d_filter_hz: 20.0  # first-order low-pass on derivative terms
