"""``python -m lmpgran`` → :func:`lmpgran.cli.main`."""

import sys

from lmpgran.cli import main

sys.exit(main())
