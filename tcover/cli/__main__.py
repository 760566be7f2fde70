"""``python -m tcover.cli``: the ``tcover`` command."""

import sys

from tcover.cli import main

sys.exit(main())
