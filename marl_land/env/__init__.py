"""The PettingZoo environment (:mod:`marl_land.env.landing`) and what it builds on.

``marl_land.env`` is this package *and* the AEC factory of the README (``marl_land.env(**kwargs)``): a
package attribute named ``env`` would be replaced by this module as soon as any submodule is imported, so
the module itself is made callable.
"""

from __future__ import annotations

import sys
import types
from typing import Any


class _CallableModule(types.ModuleType):
    def __call__(self, **kwargs: Any) -> Any:
        """The landing scene as a PettingZoo AEC env (see :func:`marl_land.env.landing.env`)."""
        from marl_land.env.landing import env

        return env(**kwargs)


sys.modules[__name__].__class__ = _CallableModule
