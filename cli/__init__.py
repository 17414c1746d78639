"""The lamic command line."""
