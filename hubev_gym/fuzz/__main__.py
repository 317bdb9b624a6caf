"""``python -m hubev_gym.fuzz``: the ``hubev-fuzz`` command."""

import sys

from hubev_gym.cli.fuzz import main

sys.exit(main())
