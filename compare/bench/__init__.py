"""Every benchmark of the project (tfcheck bench) and the timing helpers.

Light on purpose: it imports nothing, so that the command line can load one module of this
wing (an option table) without the rest."""
