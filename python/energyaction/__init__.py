"""energyaction: compose unimanual arm policies into a bimanual policy with energy-based models.

C++ core (``energyaction._core``) with Python submodules that mirror it.
"""
import os as _os

__version__ = "0.1.0"

# Development builds (plain CMake, no pip install) put _core in <build>/core; point
# ENERGYACTION_CORE_DIR there to import it together with the sources in python/.
if _os.environ.get("ENERGYACTION_CORE_DIR"):
    __path__.insert(0, _os.environ["ENERGYACTION_CORE_DIR"])  # noqa: F821

from . import _core  # noqa: E402
from .errors import FileFormatError, IntegrityWarning  # noqa: E402,F401

with_egl = bool(_core.with_egl)

# Gymnasium ids "energyaction/<task>-v0" for every built-in task (energyaction.envs.register_envs).
from .envs import register_envs as _register_envs  # noqa: E402

_register_envs()
