"""rubmap: regime maps of a vertical overhung rotor rubbing against its stator."""
__version__ = "0.2.0"

from .api import simulate  # noqa: E402,F401
