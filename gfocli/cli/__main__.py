"""``python -m gfocli.cli``: the ``gfo`` command (the tests and ``gfo bench run`` start it this way)."""

from . import main

main()
