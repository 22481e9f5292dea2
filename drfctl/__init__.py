"""drfctl: online trajectory scaling (FB and DRF) for robot manipulators.

Implements Faroni, Pagani, Legnani, "Real-time trajectory scaling for robot
manipulators", UR 2020, against a simulated or recorded Robox RP-1 stream.
"""

from __future__ import annotations


def __getattr__(name: str) -> str:
    """``drfctl.__version__``, looked up in the installed metadata on first use only (the
    lookup costs tens of ms: ``drfctl --help`` need not pay it)."""
    if name != "__version__":
        raise AttributeError(f"module 'drfctl' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("drfctl")
    except PackageNotFoundError:  # running from a source tree that is not installed
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value
