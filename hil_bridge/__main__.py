"""``python -m hil_bridge``: the same as the ``hil-bridge`` command."""

from __future__ import annotations

import sys

from hil_bridge.cli import main

sys.exit(main())
