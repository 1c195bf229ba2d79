"""The case figures, the checks' figures, what they share, and the worker process that draws them.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
