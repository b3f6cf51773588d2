"""The built-in pursuer teams (each loaded by the registry only when it is first used)."""
