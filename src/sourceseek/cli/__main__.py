"""``python -m sourceseek.cli``: the ``sourceseek`` command."""

import sys

from sourceseek.cli import main

sys.exit(main())
