"""The reproduction machinery: claims and the scorecard, the experiment registry, sweeps, the command line."""
