"""The built-in evaders (each loaded by the registry only when it is first used)."""
