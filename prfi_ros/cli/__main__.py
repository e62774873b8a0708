"""``python -m prfi_ros.cli`` is the same as ``prfi``."""

import sys

from prfi_ros.cli import main

sys.exit(main())
