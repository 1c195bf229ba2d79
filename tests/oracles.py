"""The closed-form oracles live in :mod:`compare.oracles` (the report uses them too)."""
from compare.oracles import *  # noqa: F401,F403
