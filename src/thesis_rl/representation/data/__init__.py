"""Data sets the chapters generate or load (no downloads: everything here is generated or read from
a user's file)."""

from .dsprites import FACTOR_NAMES, FACTOR_SIZES, DSprites, DSpritesNpz, factor_values

__all__ = ["DSprites", "DSpritesNpz", "FACTOR_NAMES", "FACTOR_SIZES", "factor_values"]
