"""superstat: granular gases, fluctuating temperatures and Tsallis statistics.

The public API is re-exported here; each concept lives in its own module.
"""

from superstat._precision import enable_x64, resolve_dtype

__version__ = "0.1.0"

__all__ = ["enable_x64", "resolve_dtype", "__version__"]
