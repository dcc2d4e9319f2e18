"""maps3d - singularities of spatial mechanisms: the Delta's 3D map (delta.py), Stewart's search (stewart.py), rays in q for any other (search.py)."""
