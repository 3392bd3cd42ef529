"""``python -m spmkit``: the command line (see :mod:`spmkit.cli`)."""

from ._entry import main

main()
