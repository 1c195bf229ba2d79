"""Matching the engines' solutions, the verdict, the closed-form oracles and the regression baselines.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
