"""tfcheck's indirect engine: the paper's adjoint-control shooting on chi(0)."""
