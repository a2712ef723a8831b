"""The errors pace-twin raises for bad input, as a small hierarchy.

Every class is also a :class:`ValueError`, so callers that catch ``ValueError`` keep working. The
command line turns each into one line naming the file, field or option, with exit code 2; anything
else (a bug) keeps its traceback.

=======================  ============================================================================
``PaceTwinError``        base class of all of them
``DataError``            a demonstration file, dataset folder or cell file that is malformed or implausible
``EstimatorError``       an estimator that cannot be found or made, or returned an invalid phase
``ModelError``           a policy, duration model or parameter file that cannot be used
``ConfigurationError``   a bad option or argument (a flag, a size, a ``module:attr`` name, an output path)
=======================  ============================================================================
"""

from __future__ import annotations

__all__ = ["PaceTwinError", "DataError", "EstimatorError", "ModelError", "ConfigurationError"]


class PaceTwinError(ValueError):
    """Base class: bad input to pace-twin (the message names the file, field or option)."""


class DataError(PaceTwinError):
    """A demonstration file, dataset folder or cached cell that is malformed or implausible."""


class EstimatorError(PaceTwinError):
    """An estimator that cannot be found or made, or that returned an invalid phase."""


class ModelError(PaceTwinError):
    """A policy, duration model or parameter file that cannot be used."""


class ConfigurationError(PaceTwinError):
    """A bad option or argument: a flag value, a ``module:attr`` name, an output path."""
