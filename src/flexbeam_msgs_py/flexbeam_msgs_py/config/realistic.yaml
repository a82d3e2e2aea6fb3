# flexbeam parameters: the paper's scenario as a real robot would see it. Everything not set here
# is the paper preset (paper.yaml beside this file). Use: flexbeam sil --params-file realistic
#
# The numbers describe a typical encoder-and-fieldbus setup of a research arm of this size
# (docs/robustness.md has the reasoning and the measured effect of each fault):
#
# * Encoders: 20-bit absolute single-turn encoders on the joint output side (BiSS-C/EnDat-class
#   devices sell with 19-23 bits): 2^20 = 1 048 576 counts/rev, a resolution of 2π/2^20 =
#   6.0 µrad. Electrical noise and interpolation error of such encoders are of the order of one
#   to two counts: σ_θ = 1e-5 rad (1.7 counts) per joint.
# * Velocity: no tachometer; the drive differentiates the encoder position over one cycle, so
#   θ̇ carries the quantisation step 6.0 µrad / 1 ms = 6.0e-3 rad/s and the noise
#   √2 σ_θ / 1 ms = 0.014 rad/s. No extra velocity noise is added on top.
# * Fieldbus: EtherCAT at 1 kHz (sim.rate_hz) in distributed-clock mode. The drives latch their
#   inputs at SYNC0 and the frame reaches the controller one cycle later (measurement delay 1
#   period); a command written in cycle k is applied at the next SYNC0 (torque delay 1 period).
#   Together with the loop's own period (docs/architecture.md) τ acts three periods after the state
#   it was computed from.
# * Lost samples: 0.1 % of the JointState messages, independently (burst length 1): not the bus
#   itself, which loses far fewer frames, but a ROS 2 executor on a non-real-time kernel that
#   now and then misses a 1 ms deadline.
# * Actuators: peak torques 150, 60 and 15 N m. The paper scenario needs at most about 112, 35
#   and 5 N m (gravity at θd plus the initial PD step), so the limits do not bind on a
#   converging loop, as with drives sized for the arm (they do bind once a loop diverges).
#
# * Beam: a real beam has structural damping; 0.5 % modal damping (beam.damping_ratio, the
#   physical preset's value, low for a bare metal beam). Measured (docs/robustness.md): each
#   fault alone is harmless, but the three periods of loop delay destabilise a beam mode near
#   770 rad/s of the paper's undamped beam (linear growth +1.53 1/s; `flexbeam sil` with these
#   faults and -p beam.damping_ratio:=0.0 ends 0.40 rad off target with 1898 saturated
#   periods); with the 0.5 % damping the default loop converges (final |e| 2.5e-5 rad,
#   max |u(t,l)| 3.6 mm, no saturation).
/**:
  ros__parameters:
    faults:
      seed: 1
      position_noise_std: [1.0e-5, 1.0e-5, 1.0e-5]
      velocity_noise_std: [0.0, 0.0, 0.0]
      encoder_counts_per_rev: 1048576
      velocity_from_difference: true
      measurement_delay_periods: 1
      drop_probability: 0.001
      drop_burst_length: 1
      torque_delay_periods: 1
      actuator_torque_limits: [150.0, 60.0, 15.0]
    beam:
      damping_ratio: 0.005
