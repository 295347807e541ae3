"""`python -m backend.cli` is `gaitlab`."""

import sys

from backend.cli import main

sys.exit(main())
