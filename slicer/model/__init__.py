"""The model: the mesh, the view, bricks, the edge table and the slice stack."""
