"""``python -m lightest``."""

import sys

from lightest.cli import main

sys.exit(main())
