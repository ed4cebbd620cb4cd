"""Paper 001's learning space robot: its environments and learning experiments.

Importing it registers the Gymnasium environments (``hrc/PegInCorner-v0``).
"""

from hrc_cpp.space import cognitive  # noqa: F401  (registers hrc/PegInCorner-v0)
