"""Measurement: generator evaluation (the paper's Tables 1 and 2), behaviours, layering, strikes, soak and every
benchmark. Only the CLI imports this package."""
