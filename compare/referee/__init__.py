"""The global referee: the metric, the eikonal solve, its options and its figure.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
