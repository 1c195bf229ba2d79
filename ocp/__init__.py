"""tfcheck's problem model (case files, terrain, the paper's equations) and its direct engine."""
__version__ = "0.1.0"
