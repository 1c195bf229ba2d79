"""Sweeps: the spec, the jobs and their executors, the summary.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
