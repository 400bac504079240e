"""``python -m model``: the command line (see model/cli.py)."""

from .cli import main

raise SystemExit(main())
