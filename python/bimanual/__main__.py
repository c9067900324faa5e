"""``python -m bimanual ...``: the same as the ``bimanual`` command."""

import sys

from bimanual.cli import main

sys.exit(main())
