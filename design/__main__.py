"""`python -m design`: see design.cli."""
import sys

from design.cli import main

sys.exit(main())
