"""Rigorous certification tools (interval arithmetic, existence tests)."""
