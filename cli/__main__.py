"""`python -m cli` runs the lamic command line."""

from cli.main import main

main()
