"""Placeholder: scenario loading (being written)."""


def load_scenario(path_or_name):
    raise NotImplementedError


def builtin_scenarios():
    raise NotImplementedError
