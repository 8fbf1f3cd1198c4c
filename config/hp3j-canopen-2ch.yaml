# rtms-slave on the real rig with two CAN channels: the 400 Hz layout of the rig template
# (config/hp3j-canopen.yaml, which this file extends: every key not here is the template's).
# For an RT PC with two channels, or drives without a multi-turn absolute motor encoder:
# the joints are measured by the CiA 406 absolute encoders after the gear.
#
# The budget (docs/can-canopen.md, "Bus budget"; rtms-slave --check-config prints it): six
# drives need 1445 worst-case bits a cycle, more than one 1 Mbit/s bus carries within
# max_bus_load (70 %) at 1 kHz; they fit from 2081 us on. So: drives on can0, encoders on
# can1 (each bus its own SYNC), and a 2500 us (400 Hz) loop: can0 58 %, can1 37 % worst case
# (position-only encoder TPDOs, plus one alarm read by SDO), 12 points of margin on the
# drives' bus. Check with
#   rtms-slave --check-config config/hp3j-canopen-2ch.yaml

extends: hp3j-canopen.yaml

loop:
  period_us: 2500               # the budget's, see above
  # The Touch's master samples at 1 kHz against this 400 Hz loop: no phase of a 2500 us
  # grid meets a 1000 us one the same way every cycle, so there is nothing to lock to
  # (the newest sample is under 1 ms old anyway).
  phase_lock: off

drivers:
  servo:
    params:
      interface: can0           # RIG-SPECIFIC: the six drives' bus
  # The joints measured by CiA 406 absolute encoders on their own bus, not by the drives.
  encoder:
    name: cia406
    params:
      interface: can1           # RIG-SPECIFIC: the encoders' own bus (the budget, above)
      transport: socketcan
      bitrate: 1000000
      max_bus_load: 0.7
      master_node_id: 127
      master_heartbeat_ms: 10   # the master's heartbeat on can1 (the encoders do not watch it)
      # Alone on can1 the encoder driver sends can1's SYNC: after_rpdo at the end of its read
      # (after its poll), cycle_start before it. The positions the compute uses are those of
      # the previous cycle's SYNC either way; the servo's choice
      # (config/hp3j-canopen.yaml) is the one to make.
      sync_placement: after_rpdo
      node_ids: [11, 12, 13, 14, 15, 16]                    # RIG-SPECIFIC
      counts_per_rev: [262144, 262144, 262144, 262144, 262144, 262144]  # RIG-SPECIFIC: checked against each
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
      code_sequence: device     # RIG-SPECIFIC: cw | ccw | device
      scaling: device           # RIG-SPECIFIC: on | off | device
      direction: [1, 1, 1, 1, 1, 1]                         # RIG-SPECIFIC: the joint's sign of the count
      offset_counts: [0, 0, 0, 0, 0, 0]                     # RIG-SPECIFIC: the reading at q = 0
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
      # The encoders' EDS, as the drives' (config/hp3j-canopen.yaml): one file, or one per
      # node. RIG-SPECIFIC:
      #   eds: eds/encoder.eds
