"""The one place names are checked against tables (ocp.options)."""
import pytest

from ocp.errors import CaseError
from ocp.options import check_choice, check_options


def test_check_choice_names_the_value_the_valid_ones_and_the_nearest():
    assert check_choice("radau", ("legendre", "radau"), "collocation") == "radau"
    with pytest.raises(ValueError, match=r"^unknown collocation 'raduo' \(one of legendre, radau; did you mean 'radau'\?\)$"):
        check_choice("raduo", ("legendre", "radau"), "collocation")
    with pytest.raises(ValueError, match=r"^unknown collocation 'xyz' \(one of legendre, radau\)$"):  # nothing near
        check_choice("xyz", ("legendre", "radau"), "collocation")


def test_check_options_raises_the_callers_error_with_the_field():
    check_options({"a": 1}, {"a", "bb"})
    with pytest.raises(CaseError) as e:
        check_options({"a": 1, "bbc": 2}, {"a", "bb"}, what="key", error=CaseError, field_prefix="vehicle.")
    assert e.value.field == "vehicle.bbc" and e.value.message == "unknown key 'bbc' (did you mean 'bb'?); valid keys: a, bb"
    with pytest.raises(ValueError, match=r"^f: unknown option 'q'; valid options: a, bb$"):
        check_options(["q"], {"a", "bb"}, "f")
