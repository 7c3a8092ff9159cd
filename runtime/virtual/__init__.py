"""Virtual EtherCAT drives: a line of emulated ESCs with CiA 402 drives in CST mode.

A separate process (`motionbench virtual-drives`) answers EtherCAT frames on one end
of a veth pair so that the real pysoem master runs against it. The pieces, each pure
except `server`:

- `frames`: EtherCAT frame and datagram parsing/building (ETG.1000.4);
- `esc`: one slave controller: registers, AL state machine, EEPROM interface,
  SyncManagers, FMMUs, watchdog;
- `sii`: the SII EEPROM image; `coe`: the object dictionary and SDO server;
- `drive`: the CiA 402 drive in CST mode; `line`: N slaves in a line and the shared
  two-mass plant; `server`: the AF_PACKET socket loop and fault injection;
- `veth`: creating and removing the veth pair.
"""
