"""Started first by every Python client of a Tello twin run with ``--clock sim`` (first on its PYTHONPATH):
the client's ``time`` functions follow the twin's simulated clock (:mod:`marl_land.tello.clock`).

It loads ``clock.py`` by its path, so a client interpreter without marl_land's dependencies (or without
marl_land) follows the clock too; anything else it does not touch.
"""

import os

_path = os.environ.get("MARL_LAND_TELLO_CLOCK")
_module = os.environ.get("MARL_LAND_TELLO_CLOCK_MODULE")
if _path and _module:
    import contextlib
    import importlib.util

    _spec = importlib.util.spec_from_file_location("_marl_land_tello_clock", _module)
    if _spec is not None and _spec.loader is not None:
        _clock = importlib.util.module_from_spec(_spec)
        _spec.loader.exec_module(_clock)
        with contextlib.suppress(OSError):  # the twin is gone already: nothing to follow
            _clock.install(_path)
