"""``python -m ns_granular.app.cli``: the console script."""

from __future__ import annotations

import sys

from ns_granular.app.cli import main

if __name__ == "__main__":
    sys.exit(main())
