"""Shared machinery: the scale switch, seeding, result files, statistics, the flat Adam optimiser,
config documentation, plotting, config validation and optional dependencies."""
