"""bench: FMU-based co-simulation and HIL test bench for quadrotor flight controllers.

The reference vehicle, models, controllers and specs come from Hong et al., "Attitude and Altitude
Control Design and Implementation of Quadrotor Using NI myRIO", Electronics 2023, 12, 1526.
"""

__version__ = "0.1.0"
