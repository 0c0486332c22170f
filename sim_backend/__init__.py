"""The simulator: worlds, kinematics, sensor and camera models, the firmware emulator, and log replay.

Importing this package registers its pyserial URL handlers (``replay://``) with pyserial: the
dependency points from the simulator to the I/O layer's library, never from ``drivers`` to us.
"""

import serial

if "sim_backend" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("sim_backend")
