"""The convergence study of the direct transcriptions and its report.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
