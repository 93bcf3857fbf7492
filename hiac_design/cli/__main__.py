"""``python -m hiac_design.cli``: the command line."""

from .app import main

raise SystemExit(main())
