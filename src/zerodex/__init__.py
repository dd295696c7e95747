"""ZeroDex: zero-shot long-horizon dexterous manipulation.

A VLM's 2D answers on calibrated multi-view images are lifted to 3D by multi-view fusion.
"""

from zerodex.errors import ZeroDexError

__all__ = ["ZeroDexError", "__version__"]
__version__ = "0.1.0"
