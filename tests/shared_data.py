"""Access to ../shared/data, the real third-party test data (see its README)."""

import os
import pathlib

import pytest

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"


def require_shared(*parts):
    """Path into ../shared/data; skips when absent, fails when ESTOP_REQUIRE_SHARED=1 (CI)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        message = f"shared test data missing: {path}"
        if os.environ.get("ESTOP_REQUIRE_SHARED") == "1":
            pytest.fail(message)
        pytest.skip(message)
    return path
