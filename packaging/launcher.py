"""Entry script of the packaged application (PyInstaller runs this file as ``__main__``)."""

import sys

from kinteach_gui.__main__ import main

if __name__ == "__main__":
    sys.exit(main())
