"""``python -m parachute_glide``: the same as the ``parachute-glide`` command."""

import sys

from parachute_glide.cli import main

sys.exit(main())
