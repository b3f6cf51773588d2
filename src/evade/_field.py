"""Placeholder: the fields (being written)."""


class PoissonField:
    pass


class HarmonicField:
    pass


class FieldSolution:
    pass
