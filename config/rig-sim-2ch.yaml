# rtms-slave on the virtual rig in the 400 Hz two-channel layout (config/hp3j-canopen-2ch.yaml):
# the six drives on can0, the six CiA 406 encoders on can1, 2500 us. Everything else is
# config/rig-sim.yaml's (which this file extends); the encoders' keys below are the
# two-channel template's, with the simulation's own (transport: sim and the arm's sim_
# keys, the same values as the servo's: the encoder opens first and makes the arm).
# Commissioning on it (tests/tools/bringup_test.py): rtms-slave --bringup, --jog AXIS —
# the jog's direction check needs a joint encoder of its own, which the 1 kHz layout
# (the drives' own 0x6064) does not have.
#   build/bin/rtms-slave --config config/rig-sim-2ch.yaml

extends: rig-sim.yaml

loop:
  period_us: 2500               # the two-channel layout's budget (config/hp3j-canopen-2ch.yaml)
  phase_lock: off               # a 2500 us grid against the master's 1000 us: nothing to lock to

drivers:
  servo:
    params:
      interface: can0           # all six drives
  encoder:
    name: cia406
    params:
      interface: can1           # the encoders' own bus
      transport: sim             # the virtual rig
      bitrate: 1000000
      max_bus_load: 0.7
      master_node_id: 127
      master_heartbeat_ms: 10   # the master's heartbeat on can1 (the encoders do not watch it)
      # Alone on can1 the encoder driver sends can1's SYNC: after_rpdo at the end of its read
      # (after its poll), cycle_start before it. The positions the compute uses are those of
      # the previous cycle's SYNC either way; the servo's choice is the one to make.
      sync_placement: after_rpdo
      node_ids: [11, 12, 13, 14, 15, 16]
      counts_per_rev: [262144, 262144, 262144, 262144, 262144, 262144]  # checked against each
                                # encoder's 0x6001; the total measuring range (range_counts, the wrap point of
                                # the multi-turn value) is left out: each encoder's own 0x6002 is used
      direction: [1, 1, 1, 1, 1, 1]
      offset_counts: [0, 0, 0, 0, 0, 0]  # the reading at q = 0
      # Position-only TPDOs (4 bytes); the alarms 0x6503 and warnings 0x6505 are read by SDO,
      # each every alarm_poll_ms, off the cycle. true maps them into the TPDO where the
      # encoders can (4 more bytes a cycle: can1's budget, above).
      map_alarms: false
      alarm_poll_ms: 100
      # Every PDO but TPDO1 switched off and the cyclic timer 0x6200 set to 0 at start-up:
      # encoders ship a TPDO2 on every SYNC (BEI) or a timer TPDO1 (0x6200), traffic the
      # budget does not count. false only when another device consumes them.
      unused_pdos_off: true
      sim_model: hp3j.xml
      sim_initial_q_deg: [0, 30, 20, 0, -50, 0]
      sim_brake_engage_ms: [50, 50, 50, 50, 50, 50]
