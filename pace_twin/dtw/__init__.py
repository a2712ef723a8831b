"""pace_twin.dtw: the alignment core (docs/methods.md section 1).

Offline Soft-DTW (value and expected alignment), open-end DTW / Soft-DTW phases over whole queries and
batches of queries, and the online estimator :class:`OnlineOSDTW`, for the Euclidean, squared Euclidean
and windowed-Pearson distances. Arrays are (time, dim), float64; hot loops are numba kernels. Values
beyond ``MAX_ABS`` (1e100) are refused with a ValueError: larger ones would overflow the distances.
"""

from typing import TYPE_CHECKING

from pace_twin.lazy import lazy_exports

from ._checks import MAX_ABS
from .distances import METRICS, Metric, WindowedPearson, distance_matrix, distance_row, pair_distance

if TYPE_CHECKING:  # what __getattr__ loads on first use, typed for the checker
    from .offline import alignment_phase, soft_dtw, soft_dtw_alignment
    from .online import OnlineOSDTW
    from .open_end import batch_open_end_phases, open_end_phases

#: names whose modules import the numba kernels at the top: loaded at first use, so that a process whose
#: phase streams all come from the cache (``pace_twin.estimators.phase_cache``) never imports numba
_KERNEL_MODULES = {"alignment_phase": "offline", "soft_dtw": "offline", "soft_dtw_alignment": "offline",
                   "OnlineOSDTW": "online", "batch_open_end_phases": "open_end", "open_end_phases": "open_end"}


__getattr__ = lazy_exports(__name__, _KERNEL_MODULES, globals())


__all__ = [
    "MAX_ABS",
    "METRICS",
    "Metric",
    "OnlineOSDTW",
    "WindowedPearson",
    "alignment_phase",
    "batch_open_end_phases",
    "distance_matrix",
    "distance_row",
    "open_end_phases",
    "pair_distance",
    "soft_dtw",
    "soft_dtw_alignment",
]
