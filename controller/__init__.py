"""Stabilization controller blocks of thesis chapter 3 (pure numerics: no FMI, files or boards)."""
