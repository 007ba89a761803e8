"""Co-simulation of the project's FMUs through fmpy.

``fmu`` is the thin wrapper over fmpy's FMU2Slave (variables by name, the FMU's log, one
error type); ``master`` the fixed-step Jacobi master with a connection table; ``trace``
drives one FMU with an input table; ``scenario`` maps a scenario TOML to FMU parameters;
``plot`` and ``summary`` make the figure and the one-screen summary; ``cli`` the
``airspeed-fdi cosim`` command.
"""
