"""`python -m runtime serve|run|...`: the same commands as `motionbench`."""

from __future__ import annotations

import sys

from runtime.cli import main

sys.exit(main())
