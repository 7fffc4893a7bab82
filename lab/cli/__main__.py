"""``python -m armlaws.lab.cli``: the ``armlaws`` command."""

import sys

from armlaws.lab.cli.app import main

sys.exit(main())
