"""Input/output of bmh results in exchange formats."""
