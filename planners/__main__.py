"""``python -m planners``."""

from planners.cli import main

raise SystemExit(main())
