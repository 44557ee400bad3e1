"""The ``hil-bridge`` subcommands, one module each.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``. Modules
import only the standard library at import time, so that ``hil-bridge --help`` stays quick; heavy
imports go inside ``run``.
"""
