"""KinTeach: teach collaborative robots by demonstration.

Layers (docs/architecture.md), imports pointing downward only::

    ui → engine → backends | storage → motion | robot → core
"""

__version__ = "0.1.0"
