"""Every tolerance and default of the toolkit, in one place.

Geometry code compares against these names, never against literals, so a
reader can see at a glance what "zero" means where.
"""

#: A tetrahedron whose volume is at most this fraction of ``e_ref**3`` (``e_ref``
#: the mesh's median edge length) is degenerate: it is reported and dropped.
#: Blunt fin's 77 collapsed cells have volume exactly 0.
DEGENERATE_VOLUME_RTOL = 1e-12

#: Edges shorter than this fraction of the bounds' diagonal are ignored for
#: ``e_min`` (they only occur in dropped degenerate cells, e.g. Blunt fin's
#: collapsed grid line, whose 39 edges have length exactly 0).
ZERO_EDGE_RTOL = 1e-12

#: Nyquist spacing is strictly below ``e_min``: the region count is
#: ``floor(extent / e_min) + 1``.  No extra safety margin is applied.
NYQUIST_MARGIN = 0.0

#: Default number of z-regions (one slicing plane each).
DEFAULT_REGIONS = 32

#: Default image size (width, height).
DEFAULT_IMAGE_SIZE = (512, 512)

#: Relative tolerance used by tests comparing float64 slicing results of two
#: methods (they share no arithmetic order guarantee).
SLICE_ATOL = 1e-9

#: A vertex whose depth is within this fraction of the depth extent of a
#: slicing plane is moved onto the plane (so it is welded rather than giving a
#: sliver and near-duplicate slice vertices). Applied by every slicing method.
PLANE_SNAP_RTOL = 1e-10

# ------------------------------------------------------------- rendering
#: Entries of the transfer function's lookup table (the GL texture width).
#: The table is the transfer function's definitive piecewise-linear form.
LUT_SIZE = 1024

#: Default background colour of rendered images (sRGB-encoded values).
DEFAULT_BACKGROUND = (0.0, 0.0, 0.0)

#: Default opacity convention: Max's emission-absorption with VTK's
#: unstructured-mapper scaling, alpha' = 1 - exp(-opacity * ds / unit_distance).
DEFAULT_OPACITY_MODEL = "exponential"

# ------------------------------------------------------------- image quality (metrics)
#: SSIM (Wang et al. 2004): Gaussian window sigma, truncation (radius
#: ``int(truncate * sigma + 0.5)`` = 5, an 11 x 11 window) and constants.
SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
SSIM_K1 = 0.01
SSIM_K2 = 0.03

#: ``mask="foreground"``: an RGBA pixel is foreground when its alpha exceeds
#: this; an RGB pixel when a channel differs from the background by more than
#: half an 8-bit step.
FOREGROUND_ALPHA = 0.0
FOREGROUND_RGB_ATOL = 0.5 / 255

# ------------------------------------------------------------- exact reference
#: Ray pieces whose dimensionless optical terms satisfy ``A + |B| <= this``
#: (optically thin) are integrated with Gauss-Legendre quadrature; thicker
#: ones in closed form (erfcx / Dawson), see :mod:`slicer.reference`.
REFERENCE_THIN = 1.0

#: Gauss-Legendre nodes for optically thin pieces (error below 1e-17, bound in
#: :mod:`slicer.reference` and tested against adaptive quadrature).
REFERENCE_GAUSS_NODES = 16

#: Pixel-tet candidate pairs processed at once by the reference (memory bound:
#: about 1 kB of temporaries a pair).
REFERENCE_MAX_PAIRS = 1_000_000

# ------------------------------------------------------------- Yagel et al. baseline
#: Stated drift bound of Yagel et al.'s incremental intersection points: after
#: ``n`` plane-to-plane increments a vertex's x, y, scalar and weight are within
#: ``YAGEL_DRIFT_ULPS_PER_PLANE * (n + 4) * eps * scale`` of a direct recomputation
#: from the edge's endpoints (``scale`` the largest magnitude of the quantity).
#: One rounding of ``state + slope * dz`` per plane; tests/test_yagel.py checks it.
YAGEL_DRIFT_ULPS_PER_PLANE = 1.0
