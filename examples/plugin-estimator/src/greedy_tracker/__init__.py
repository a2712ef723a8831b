# greedy_tracker: a greedy tracker that only moves forward along the reference (the README's example)
import numpy as np


class GreedyTracker:
    """Phase = index of the nearest reference sample among the next ``lookahead`` ones, / (n - 1)."""

    search_space = {"lookahead": ("int", 2, 40)}  # makes `pace-twin tune --estimator greedy-tracker` work

    def __init__(self, lookahead: int = 10):
        if isinstance(lookahead, bool) or not isinstance(lookahead, int) or lookahead < 1:
            raise ValueError(f"lookahead: expected an integer >= 1, got {lookahead!r}")
        self.lookahead = lookahead
        self.params = {"lookahead": lookahead}

    def prepare(self, reference, training, dt):
        self.reference = np.asarray(reference, dtype=float)

    def start(self):
        self.j = 0

    def update(self, sample):
        try:
            x = np.asarray(sample, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"sample: expected a vector of numbers, got {sample!r:.40}") from None
        if x.shape != self.reference.shape[1:] or not np.all(np.isfinite(x)):
            raise ValueError(f"sample: expected {self.reference.shape[1]} finite numbers, got {x!r}")
        # checked first, so a rejected sample leaves self.j unchanged
        window = self.reference[self.j : self.j + self.lookahead]
        self.j += int(np.argmin(np.linalg.norm(window - x, axis=1)))
        return self.j / (len(self.reference) - 1)
