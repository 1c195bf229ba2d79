"""Anyone's path against the optimum: ``tfcheck judge`` (read a planner's path, cost it on the
case's surface, judge it against the engines' minima), the pytest helper for optimiser teams, and
the published reference optima (``tfcheck references``).

Light on purpose: it imports nothing, so that the command line can load one module of this wing
without the rest."""
