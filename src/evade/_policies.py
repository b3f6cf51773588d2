"""Placeholder: built-in policies (being written)."""
