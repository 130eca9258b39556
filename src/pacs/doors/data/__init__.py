"""Data shipped with the doors world (learned improvement models)."""
