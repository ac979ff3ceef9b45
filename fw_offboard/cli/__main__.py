"""``python -m fw_offboard.cli``: the same as ``fw-offboard``."""

import sys

from fw_offboard.cli import main

sys.exit(main())
