"""KinTeach: teach collaborative robots by demonstration.

Layers (SPEC §4), imports pointing downward only::

    ui → engine → backends | storage → motion | robot → core
"""

__version__ = "0.1.0"
