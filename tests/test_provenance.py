"""Provenance: one module gathers library versions for every manifest."""

from importlib import metadata

import numpy as np

from pace_twin.provenance import KEY_LIBRARIES, library_version, library_versions


def test_versions_of_installed_and_missing_distributions():
    v = library_versions(("numpy", "no-such-distribution-pace-twin"))
    assert v["numpy"] == metadata.version("numpy") == np.__version__
    assert v["no-such-distribution-pace-twin"] is None
    assert v["python"] and v["platform"]
    assert set(library_versions()) == {"python", "platform", *KEY_LIBRARIES}
    assert library_version("numpy") is library_version("numpy")  # looked up once
