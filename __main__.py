"""``python -m coordsim``: the command line."""
import sys

from coordsim.cli import main

sys.exit(main())
