# rtms-slave on the virtual rig: the real rig's template, config/hp3j-canopen.yaml, run
# end to end at 1 kHz — CANopen start-up, SYNC, PDOs, heartbeats — over simulated,
# bit-timed CAN buses (can0, can1, can2 with two drives each, as the template lays them
# out; the joint feedback the drives' own 0x6064) against simulated CiA 402 drives on the
# MuJoCo arm, with the master link on loopback. (The 400 Hz two-channel layout,
# config/hp3j-canopen-2ch.yaml, runs on the virtual rig in the tests: drives on can0, CiA
# 406 encoders on can1, tests/drivers/virtual_rig_test.cpp.) Everything below differs from the template; every other
# value is the template's (extends:, docs/deployment.md "Extending another config file").
# Run:
#   build/bin/rtms-slave  --config config/rig-sim.yaml
#   build/bin/rtms-master --config config/sim-master.yaml
# The bus budget of this layout: build/bin/rtms-slave --check-config config/rig-sim.yaml
# The SYNC placement is the template's (sync_placement: after_rpdo); both placements
# measured on the 400 Hz layout, SYNC jitter and latency: bench/sync-placement (set one
# with --set drivers.servo.params.sync_placement=cycle_start).
# What the virtual rig models and leaves out: drivers/include/rtms/sim/virtual_bus.hpp.

extends: hp3j-canopen.yaml

loop:
  cpu: -1                       # a development machine: no isolated core
  hold_dma_latency: false
  require_rt: false             # warn, do not refuse, without SCHED_FIFO

net:                            # the link on loopback, as config/sim.yaml
  bind_address: 127.0.0.1
  peer_address: 127.0.0.1
  allowed_peers: ["127.0.0.1"]
  key_file: out/rtms-sim.key    # 32 random bytes, mode 600: build/bin/rtms-keygen out/rtms-sim.key
                                # from the repo root (tools/demo makes it too)
  thread:
    cpu: -1                     # a development machine: not pinned (priority 70 kept)

drivers:
  servo:
    params:
      transport: sim            # the virtual rig instead of SocketCAN
      # The template's gear ratios are placeholders (1); the simulated arm has the motor
      # torques of config/hp3j.xml behind reducers, so rated torque × gear ratio covers
      # the PID's u_max_nm: 127, 127, 51, 9.6, 9.6, 4.8 N·m at 1000 ‰.
      gear_ratio: [100, 100, 80, 60, 60, 30]
      # A development machine's kernel (not PREEMPT_RT) stalls the loop for 10 ms and more
      # now and then; the drives would fault on their RPDO deadline, as real ones do when
      # the master stalls. On the rig keep the template's 10 ms.
      rpdo_deadline_ms: 100
      # The simulated motors' own wiring, +1 each whatever `direction` says: a `direction`
      # that differs is a sign error here as on a rig, and `rtms-slave --jog AXIS` refuses
      # it (docs/can-canopen.md, "Bringing up an unknown drive").
      sim_direction: [1, 1, 1, 1, 1, 1]
      # Likewise their watch on the master's heartbeat, which the loop sends: on the rig the
      # template's 30 ms.
      drive_master_timeout_ms: 200
      # brake_engage_ms is the template's (50 each: what the config believes, what a stop
      # waits with the torque on); sim_brake_engage_ms below is the simulated brakes' truth.
      # The simulated drives' own speed loop, which runs their quick stop and holds the arm
      # at its end, at the joint: tuned per axis as commissioning leaves a drive (a PI loop;
      # the factory P loop, sim_speed_integral_ms 0, lets gravity drag axis 2 down through
      # a fault stop). docs/can-canopen.md, "Fault reactions".
      sim_speed_gain_nms: [200, 200, 100, 20, 20, 20]
      sim_speed_integral_ms: [20, 20, 20, 20, 20, 20]
      # The simulated arm, made by the servo (no encoder bus: the template's encoder is the
      # drives' own position; with a cia406 encoder, which opens first, it makes the arm
      # from these same keys, and they go to its params).
      sim_model: hp3j.xml
      sim_initial_q_deg: [0, 30, 20, 0, -50, 0]
      # Per joint, ms from its drive leaving operation enabled and quick stop active, or from
      # its 0x60FE "set brake", to its brake holding (gravity sags a joint without torque
      # meanwhile); 0 = a brake that holds at once.
      sim_brake_engage_ms: [50, 50, 50, 50, 50, 50]

telemetry:
  path: out/rig-sim-telemetry.csv
  live: {enabled: true}   # the operator page at http://127.0.0.1:8765/ (a simulation)

supervisor:
  # The virtual rig runs on a development machine (not PREEMPT_RT): an overrun storm is the
  # host's stall, not the loop's, so it holds the arm until the overruns are quiet instead
  # of latching FAULT. The real rig keeps the template's fault.
  overrun_action: hold
  # 0.5 s: this VM overruns once or twice a second even when nothing else runs, so 2 s
  # without one held tools/demo's first session for 16 s; a host still stalling after the
  # half second holds again, as a new storm.
  overrun_quiet_s: 0.5
