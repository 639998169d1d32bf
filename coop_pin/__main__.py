"""Run the coop-pin command line: `python -m coop_pin`."""

from .app.cli import main

raise SystemExit(main())
