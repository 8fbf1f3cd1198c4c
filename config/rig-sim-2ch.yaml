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
                                # encoder's 0x6001 (with scaling off: its native resolution 0x6501); the total
                                # measuring range (range_counts, the wrap point of the multi-turn value) is left
                                # out: each encoder's own is used (0x6002; scaling off: 0x6501 × 0x6502)
      # The operating parameters 0x6000, read and logged every start-up: code_sequence (bit 0:
      # cw, the count rising clockwise seen on the shaft, or ccw) and scaling (bit 2: on, the
      # counts in 0x6001/0x6002's units, or off, the native 0x6501/0x6502 — ASM ships off),
      # each written and read back when set, left as the encoder has it with `device`.
      # code_sequence and direction both turn the sign: set code_sequence for the rig's
      # encoders alike (a spare is then set the same way) and direction per joint, never both
      # for one inversion; offset_counts is a reading taken in the code sequence set.
      code_sequence: device     # cw | ccw | device
      scaling: device           # on | off | device
      direction: [1, 1, 1, 1, 1, 1]  # the joint's sign of the count
      offset_counts: [0, 0, 0, 0, 0, 0]  # the reading at q = 0
      # Position-only TPDOs (4 bytes); the alarms 0x6503 and warnings 0x6505 are read by SDO,
      # each every alarm_poll_ms, off the cycle. true maps them into the TPDO where the
      # encoders can (4 more bytes a cycle: can1's budget, above).
      map_alarms: false
      alarm_poll_ms: 100
      # Every PDO but TPDO1 switched off at start-up: encoders ship a TPDO2 on every SYNC
      # (BEI), traffic the budget does not count. false only when another device consumes
      # them. The cyclic timer 0x6200 (a timer TPDO1: ASM ships 100 ms) is set to 0 and read
      # back either way.
      unused_pdos_off: true
      # An encoder without a heartbeat producer (0x1017 absent) is node-guarded: 0x100C and
      # 0x100D written, a guarding request every guard_time_ms, lost after guard_time_ms ×
      # life_time_factor without a valid answer (as a heartbeat past heartbeat_timeout_ms).
      # The budget counts each encoder at the dearer of heartbeat and guarding. 0: none.
      guard_time_ms: 100
      life_time_factor: 3
      sim_model: hp3j.xml
      sim_initial_q_deg: [0, 30, 20, 0, -50, 0]
      sim_brake_engage_ms: [50, 50, 50, 50, 50, 50]
