"""``python -m origami`` runs the command line."""

import sys

from origami.cli import main

sys.exit(main())
