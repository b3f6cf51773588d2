"""Placeholder: the simulator (being written)."""


class Result:
    pass


def simulate(scenario):
    raise NotImplementedError
