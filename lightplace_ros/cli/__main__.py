"""``python -m lightplace_ros.cli`` = the ``lightplace`` command."""
import sys

from lightplace_ros.cli import main

sys.exit(main())
