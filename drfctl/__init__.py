"""drfctl: online trajectory scaling (FB and DRF) for robot manipulators.

Implements Faroni, Pagani, Legnani, "Real-time trajectory scaling for robot
manipulators", UR 2020, against a simulated or recorded Robox RP-1 stream.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("drfctl")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
