"""The reproduction machinery: claims, scorecard, experiment registry, sweeps, command line."""
