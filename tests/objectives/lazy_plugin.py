"""A third-party-style objective for the registry tests (imported lazily)."""


class MyObjective:
    name = "my"

    def __init__(self, weight: str | float = 1.0):
        self.weight = float(weight)

    def build(self, structure, geometry, space=None):  # pragma: no cover - not solved here
        raise NotImplementedError

    def reward(self, structure, space=None) -> float:  # pragma: no cover
        return 0.0
