"""``python -m ikbench.bench.cli``: the ``ikbench`` command."""

import sys

from ikbench.bench.cli import main

sys.exit(main())
