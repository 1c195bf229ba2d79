"""The closed-form oracles live in :mod:`compare.oracles` (the report uses them too)."""
from compare.oracles import *  # noqa: F401,F403
from compare.oracles import catenary_cylinder_k0, flat, inclined_plane_k0, sphere_conjugate_point, sphere_distance, zermelo_constant, zermelo_shear  # noqa: F401
