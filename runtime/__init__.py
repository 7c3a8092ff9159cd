"""motionbench runtime: the isolated real-time side of the bench.

The runtime owns everything that touches the plant: plant backends (simulator,
EtherCAT), the control blocks, the safety supervisor, the real-time loop process,
telemetry to rerun and the command socket the console talks to.
"""

from __future__ import annotations

__version__ = "0.1.0"
