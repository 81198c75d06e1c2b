"""The backend contract (backend_contract.py) run over every backend available here."""

from __future__ import annotations

from tests.hal.backend_contract import BackendContract


class TestSimContract(BackendContract):
    url = "sim://tomei3?payload_kg=0&initial_error_mm=24"


class TestSimNoisyContract(BackendContract):
    url = "sim://tomei3?counts_per_rev=4096&noise_rad=1e-4&noise_rad_s=1e-3&seed=7"
