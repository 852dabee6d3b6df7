"""Entry script of the packaged application (PyInstaller runs this file as ``__main__``)."""

import multiprocessing
import sys

from kinteach_gui.__main__ import main

if __name__ == "__main__":
    # The UR driver runs in a spawned process; in a bundle that process is this executable again.
    multiprocessing.freeze_support()
    sys.exit(main())
