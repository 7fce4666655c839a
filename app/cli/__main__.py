"""`python -m app.cli`: the same as `assist`."""

import sys

from app.cli import main

sys.exit(main())
