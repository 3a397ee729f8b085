"""One module per CLI verb (see cosim.cli)."""
