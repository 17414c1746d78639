"""Pure numerics: numpy arrays in, numpy arrays out. Imports nothing else from lamic."""
