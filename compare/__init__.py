"""tfcheck's harness: the command line, and (with the engines) comparison, reports and regression checks."""
