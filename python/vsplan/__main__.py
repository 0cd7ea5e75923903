"""``python -m vsplan``: the command line (see vsplan.cli)."""

from vsplan.cli import main

raise SystemExit(main())
