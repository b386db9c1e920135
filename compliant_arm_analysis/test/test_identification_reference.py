"""The fits give the results stored in identification_reference.json to 1e-9 relative: seeded synthetic
inputs (identification_cases.py says how they and the file were made), with and without the damping term,
with fewer and more samples than the stored score batches, and through the kinematics stage."""
from __future__ import annotations

import json

import identification_cases as cases  # this folder is on pytest's pythonpath
import numpy as np
import pytest

STORED = json.loads(cases.REFERENCE.read_text())["cases"]


def assert_same(new: dict, old: dict, where: str) -> None:
    for name in cases.FIELDS:
        a, b = new[name], old[name]
        if b is None:
            assert a is None, f"{where}.{name}"
            continue
        b = np.asarray(b, float)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * (np.max(np.abs(b)) or 1.0),
                                   err_msg=f"{where}.{name}")
    assert new["correlation_lag"] == old["correlation_lag"], f"{where}.correlation_lag"
    assert new["samples"] == old["samples"], f"{where}.samples"
    assert new["effective_samples"] == pytest.approx(old["effective_samples"], rel=1e-9), f"{where}.effective_samples"


def test_every_input_has_stored_results():
    assert sorted(STORED) == sorted(cases.INPUTS)


@pytest.mark.parametrize("name", sorted(cases.INPUTS))
def test_fits_give_the_stored_results(name):
    x, w, v = cases.case_input(name)
    np.testing.assert_allclose(cases.input_digest(x, w, v), STORED[name]["input_digest"], rtol=1e-12,
                               err_msg=f"{name}: the seeded input itself changed (numpy's random stream?), "
                                       "not the fit: see identification_cases.py")
    fits = dict(cases.fits_of(x, w, v))
    assert sorted(fits) == sorted(STORED[name]["fits"])
    for kind, fit in fits.items():
        assert_same(cases.fit_record(fit), STORED[name]["fits"][kind], f"{name} {kind}")
