"""The referee's tests need agd and hfmpy (CPython >= 3.12). Without them they skip, unless
TFCHECK_REQUIRE_REFEREE=1 (set by .ci/run on Python >= 3.12), where a missing referee fails."""
import os

import pytest

from compare.referee.solve import referee_available

REQUIRE = "TFCHECK_REQUIRE_REFEREE"


def require_referee():
    """Skip the calling test when agd/hfmpy are missing; fail instead when $TFCHECK_REQUIRE_REFEREE=1."""
    ok, why = referee_available()
    if ok:
        return
    if os.environ.get(REQUIRE) == "1":
        pytest.fail(f"{REQUIRE}=1 but {why}")
    pytest.skip(why)


@pytest.fixture
def hfm():
    """A fixture form of :func:`require_referee`."""
    require_referee()
