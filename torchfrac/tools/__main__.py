"""``python -m torchfrac.tools COMMAND ...``: the ``torchfrac`` command without its console script."""

from torchfrac.tools import main

raise SystemExit(main())
