"""Live ground-station monitor: the diagnosis on a MAVLink stream.

``airspeed-fdi monitor CONNECTION --config aircraft.toml [--log out.csv]``.  One module per
idea, data flowing one way:

- :mod:`~airspeed_fdi.monitor.link`: the pymavlink connection, signing, what is dropped;
- :mod:`~airspeed_fdi.monitor.clock`: the stream's clock (time_boot_ms), kept monotone;
- :mod:`~airspeed_fdi.monitor.live`: messages -> uniform rows, causally (the tlog reader's
  message table and zero-order hold);
- :mod:`~airspeed_fdi.monitor.nprop`: n_prop from throttle when rpm is missing;
- :mod:`~airspeed_fdi.monitor.session`: the loop, the diagnoser, the CSV, alarms, link watch;
- :mod:`~airspeed_fdi.monitor.alarm`: the ``--on-alarm`` command;
- :mod:`~airspeed_fdi.monitor.view`: the terminal view (rich) or headless event lines;
- :mod:`~airspeed_fdi.monitor.cli`: the command.
"""

from airspeed_fdi.monitor.link import Link, LinkError
from airspeed_fdi.monitor.live import LiveTable
from airspeed_fdi.monitor.session import Monitor

__all__ = ["Link", "LinkError", "LiveTable", "Monitor"]
