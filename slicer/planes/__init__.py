"""Plane placement: z-regions, Nyquist and relaxed spacing, adaptive spacing, progressive refinement, quality targets."""
