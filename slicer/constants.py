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

#: Tets per brick of the hierarchical z-regions (:mod:`slicer.model.bricks`): small bricks
#: cull best at few planes (../docs/performance.md, "Hierarchical z-regions").
BRICK_TETS = 256

#: ``bricks = "auto"`` uses bricks for meshes of at least this many tets (smaller
#: ones slice flat: the per-view bookkeeping would not pay).
BRICK_AUTO_MIN_TETS = 50_000

#: A frame opens its bricks only when they hold at most this fraction of the tets;
#: past it the flat pass is as fast (most bricks are touched at many planes).
BRICK_AUTO_MAX_OPEN = 0.25

# ------------------------------------------------------------- choices (CLI and API)
#: Slicing methods: the paper's z-regions, Yagel et al.'s sweep, brute force.
SLICING_METHODS = ("zregion", "yagel", "brute")

#: The slicing method when none is given.
DEFAULT_SLICING_METHOD = "zregion"

#: Implementations of the z-region kernel (``backend=``).
BACKENDS = ("numpy", "jax")

#: Image makers (``renderer=``): OpenGL, or the NumPy software compositor.
RENDERERS = ("gl", "software")

#: ``renderer=`` of the API when none is given: OpenGL when a context can be made,
#: else the software compositor. The CLI's default is :data:`CLI_RENDERER`.
DEFAULT_RENDERER = "auto"

#: ``--renderer`` when none is given (a missing OpenGL is an error there).
CLI_RENDERER = "gl"

#: Where the slices are computed (``slicing=``): CPU kernels, or a geometry shader.
SLICING_DEVICES = ("cpu", "gpu")

#: Colour spaces colour interpolation can run in.
COLOR_SPACES = ("srgb", "oklab", "cielab", "cam16ucs")

#: Camera projections (``View.projection``, scene ``[view] projection``).
PROJECTIONS = ("parallel", "perspective")

#: Default vertical view angle of a perspective view, degrees (VTK's ``Camera.ViewAngle``).
DEFAULT_VIEW_ANGLE = 30.0

#: The viewer's first camera for a mesh without a registered view: pyvista's
#: isometric default (its theme's camera ``position = (1, 1, 1)``,
#: ``viewup = (0, 0, 1)``), i.e. looking along -(1, 1, 1) with +z up.
ISOMETRIC_DIRECTION = (-1.0, -1.0, -1.0)
ISOMETRIC_VIEW_UP = (0.0, 0.0, 1.0)

#: Slab opacity conventions (``opacity_model=``): VTK's unstructured mappers'
#: ``1 - exp(-a ds / u)``, or VTK's image ray caster's ``1 - (1 - a)^(ds / u)``.
OPACITY_MODELS = ("exponential", "vtk-image")

#: Ray blending modes (``blending=``, pyvista's ``add_volume(blending=...)``):
#: emission-absorption, maximum / minimum intensity projection, the average and
#: the sum of the opacity-weighted scalar along the ray (VTK's blend modes;
#: ``docs/optics.md`` section 8).
BLEND_MODES = ("composite", "maximum", "minimum", "average", "additive")

#: Phong lighting of ``shade=True`` (pyvista's ``add_volume`` defaults: ambient,
#: diffuse, specular, specular power), with a headlight (``docs/optics.md`` section 9).
SHADE_AMBIENT = 0.0
SHADE_DIFFUSE = 0.7
SHADE_SPECULAR = 0.2
SHADE_SPECULAR_POWER = 10.0
#: Largest specular power accepted (VTK's ``vtkVolumeProperty`` clamps to 128).
SHADE_MAX_SPECULAR_POWER = 128.0

#: Default image size (width, height).
DEFAULT_IMAGE_SIZE = (512, 512)

#: Largest image side any renderer accepts (the GL context may allow less).
MAX_IMAGE_SIDE = 16384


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
#: Default ray blending: emission-absorption (``BLEND_MODES``).
DEFAULT_BLENDING = "composite"

#: Near plane of a perspective view, as a fraction of the camera's distance to the
#: focal point: every renderer (and the reference) draws only view depths at least
#: this far in front of the eye, so a camera inside the mesh never draws planes
#: behind it, inverted (VTK's near-plane tolerance for 24-bit depth is the same 1e-3).
PERSPECTIVE_NEAR_RTOL = 1e-3

# ------------------------------------------------------------- levels of detail (lod)
#: Reductions (fraction of the stack's triangles removed) of the default LoD levels.
LOD_LEVELS = (0.0, 0.5, 0.75, 0.9, 0.95)

#: Named levels accepted wherever a reduction is (``lod.apply_lod(stack, "low")``).
LOD_NAMED_LEVELS = {"full": 0.0, "high": 0.5, "medium": 0.75, "low": 0.9, "lowest": 0.95}

#: Height of the whole scalar range relative to the slice extent in the lifted
#: height field (x, y, w * s) that fast-simplification decimates (measured in
#: docs/lod.md: the lowest scalar error at equal triangle counts).
LOD_WEIGHT = 1.0

#: The decimation run goes this much further than the coarsest level asked for
#: (as a fraction of that level's triangles: 0.3 records 0.95 down to 0.965), so
#: that level's cut can lengthen its prefix to make up for the collapses
#: fold-over repair undoes.
LOD_RECORD_MARGIN = 0.3

#: fast-simplification's ``agg`` (its default): how fast the collapse threshold grows.
LOD_AGGRESSIVENESS = 7.0

#: fast-simplification stops when every remaining collapse would turn a triangle's
#: normal by more than about 78 degrees from the one it had when the run started,
#: or would leave a nearly degenerate triangle (the steeper the lifted field and
#: the thinner the triangles, the sooner). With the outline pinned it is run once
#: (the outline is what stops it then) ...
LOD_MAX_PASSES = 1

#: ... with the outline simplified, again on its own output (vertices back at
#: original positions, so the flip test starts from the current normals), up to
#: this many passes in all ...
LOD_OUTLINE_PASSES = 3

#: ... while a pass removes at least this fraction of the remaining triangles ...
LOD_PASS_MIN_GAIN = 0.05

#: ... each lifting the scalar this much less than the one before (flatter: fewer
#: collapses fail the flip test) ...
LOD_PASS_WEIGHT_DECAY = 0.3

#: ... and seeing positions smoothed this many times (interior vertices halfway to
#: their neighbours' mean: thin triangles fatten, so fewer fail the degenerate
#: test). Only fast-simplification's guide moves; levels keep original vertices.
LOD_GUIDE_SMOOTHING = 10

#: Slices with fewer triangles than this are kept as they are (nothing to gain,
#: and their vertices are nearly all on the outline anyway).
LOD_MIN_TRIANGLES = 8

#: A decimated triangle whose signed area is below ``-LOD_FOLD_RTOL * extent**2``
#: (``extent`` the stack's xy extent) is folded over; collapses are undone
#: until none is.  Round-off of an area is about 1e-16 * extent**2.
LOD_FOLD_RTOL = 1e-12

#: Quadric errors (lifted units: extent 1, scalar range ``weight``) closer than
#: this to a cluster's smallest count as ties when choosing the original vertex
#: that stands for the cluster; ties go to the member nearest its centroid.
LOD_QUADRIC_TIE = 1e-12

#: The front door keeps this many decimation runs (with their levels) for renders
#: that keep the view (transfer function edits, clip ranges), least recently
#: used first out ...
LOD_CACHE_ENTRIES = 2

#: ... and at most this many bytes of them (a larger one is not kept).
LOD_CACHE_BYTES = 512 * 2**20

#: Barycentric tolerance (relative) of point location in decimated slices: an
#: original vertex on a decimated edge belongs to either triangle.
LOD_LOCATE_TOL = 1e-9

# ------------------------------------------------------------- image quality (metrics)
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

#: Gauss-Legendre rules for optically thin pieces: ``(max A + |B|, nodes)``, the
#: thinnest first. Their error bounds (:func:`slicer.reference.gauss_error_bound`)
#: are 4e-19, 2e-20 and 3e-23; tested against adaptive quadrature.
REFERENCE_GAUSS_TIERS = ((0.005, 4), (0.05, 6), (1.0, 12))

#: Ray pieces integrated at once (memory bound: about 400 bytes a piece).
REFERENCE_MAX_PIECES = 1_000_000

#: Edge functions (pixel centre against a projected mesh edge) whose
#: floating-point error bound exceeds this fraction of their value are
#: recomputed in exact rational arithmetic: their signs decide which tets a
#: ray crosses, their values where it enters and leaves them (rare: a pixel
#: centre within about 1e-7 of a projected edge, relative to its length).
REFERENCE_EXACT_RTOL = 1e-9

#: Pixel-tet candidate pairs processed at once by the reference (memory bound:
#: about 1 kB of temporaries a pair).
REFERENCE_MAX_PAIRS = 1_000_000

#: Default transfer-function ``unit_distance`` when a mesh has no registered
#: one: this fraction of the mesh's bounds diagonal.
DEFAULT_UNIT_DISTANCE_FRACTION = 0.1

#: pyvista's ``n_colors`` default (``add_volume``): entries of its lookup table.
PYVISTA_N_COLORS = 256

#: pyvista clips every opacity it hands VTK to this (``LookupTable.to_opacity_tf``).
PYVISTA_MAX_OPACITY = 0.998

# ------------------------------------------------------------- adaptive slicing
#: Depth bins of the adaptive error model per Nyquist region (finer than any
#: region it can place), and at least this many bins.
ADAPTIVE_BINS_PER_NYQUIST = 4
ADAPTIVE_MIN_BINS = 1024

# ------------------------------------------------------------- quality targets (slicer.planes.quality)
#: Convergence order of mean CIEDE2000 in the plane count, ``ΔE ∝ planes^-p``:
#: the image-quality study's fit (exponents 1.00 to 1.07, docs/results.md).
QUALITY_ORDER = 1.0

#: A measured order is clipped to this range (pilots far from the asymptotic
#: regime can give anything).
QUALITY_ORDER_RANGE = (0.5, 2.0)

#: A measured order below this says the pilots are not yet in the asymptotic
#: regime: the measured (slower) order is used and another pilot is made.
QUALITY_ORDER_ASYMPTOTIC = 0.85

#: Resolution of the first pilot render (its lattice has this many minus one planes).
QUALITY_PILOT_START = 8

#: The error of the finest pilot is estimated from its difference with the
#: pilot this many doublings coarser (2: a quarter as fine): far enough apart
#: that the difference has the error's own distribution (its 95th percentile too).
QUALITY_COMPARE_LEVELS = 2

#: The final render refines the finest pilot at most this many times; a target
#: further away gets another pilot (a doubling) first.
QUALITY_MAX_REFINE = 8

#: Targets above this are refused: CIEDE2000 of black against white is 100.
QUALITY_MAX_TARGET = 100.0

#: Copies of the final stack alive at the memory peak of a quality render (the
#: merged stack, the parts it is merged from, the GL buffers): the memory ceiling.
QUALITY_PEAK_STACKS = 3

#: ``--adaptive`` quality targets space planes with the adaptive density of
#: this plane budget (its shape; the count is the target's).
QUALITY_ADAPTIVE_BUDGET = 1024

# ------------------------------------------------------------- viewer (slicer.viewer.scheduler)
#: Planes of the very first frame, before anything is measured (a probe).
PROBE_PLANES = 8

#: Fewest planes of an interactive frame.
MIN_PLANES = 1

#: Seconds without input before refinement starts.
IDLE_SECONDS = 0.2

#: An interactive frame may have at most this many times the planes of the
#: previous one (a wrong prediction costs one slow frame, not many).
MAX_GROWTH = 2.0

#: Part of the budget that a predicted frame may fill (the rest absorbs the
#: noise of the measurements and the event loop's own work).
BUDGET_FILL = 0.75

#: A new view's frame takes the planned plane count off the refinement ladder
#: (uniform planes) when the ladder's coarsest level would draw fewer than this
#: fraction of it: the ladder's levels halve, so between two of them the budget
#: would go unspent while orbiting; the first refinement pass slices the level.
OFF_LADDER_FILL = 0.8

#: Part of the budget a predicted frame may fill while every frame so far had
#: about one size: the fits then go through the origin and bound larger frames
#: from above, so the next size up is tried when even that bound fits (else a
#: steady drag would stay at the first size whatever the budget allows).
BOUND_FILL = 0.9

#: Seconds from the last input within which the still frame should be shown:
#: refinement passes are skipped (straight to the target) when showing the next
#: one would make it late, as far as the measured costs tell.
STILL_SECONDS = 3.0

#: A pass costing at most this fraction of the rest of the refinement is
#: shown even when the still frame is late (each level doubles the planes, so
#: the coarse passes cost little and show progress).
CHEAP_PASS = 0.25

# ------------------------------------------------------------- VTK peers
#: Seconds a VTK peer mapper may take (first frame included) before it is
#: killed and recorded as a timeout.
PEER_TIMEOUT = 600.0

# ------------------------------------------------------------- sweeps (slicer.sweep)
#: Combinations one sweep may have (the product is counted before it is built).
SWEEP_MAX_TASKS = 100_000

#: Times a task may lose its worker (killed, out of memory, a crash) before it
#: is recorded as failed (Dask's ``distributed.scheduler.allowed-failures``).
SWEEP_ALLOWED_FAILURES = 3

#: Seconds to wait for a scheduler to answer, and for its first worker.
SWEEP_CONNECT_TIMEOUT = 20.0

#: Seconds a distributed frame (``slicer render --scheduler``) waits for a
#: scheduler to answer, and for its workers.
DISTRIBUTED_CONNECT_TIMEOUT = 5.0

#: Hex digits of the scene hash that names a combination's outputs.
SWEEP_HASH_DIGITS = 16

#: Images a contact sheet shows at most (the first ones, in sweep order).
SWEEP_SHEET_MAX = 400

# ------------------------------------------------------------- memory (slicer.memory)
#: Share of the memory available now (``psutil``; ``RLIMIT_AS`` when set) that
#: one planned allocation may take before it is refused with a clear error.
MEMORY_FRACTION = 0.8

#: Bytes of a slice stack per cut tet-plane pair (vertices, scalars, edge ids,
#: weights, triangles): 64.7 measured on the default mesh at 32 to 3,000
#: regions (``python -m experiments.memory_probe`` prints it).
STACK_BYTES_PER_PAIR = 65

#: Peak bytes of slicing per candidate pair (the stack plus the per-chunk parts
#: it is assembled from): 130 measured with tracemalloc at 1,000 and 3,000
#: regions on the default mesh (up to 225 at 32 regions, where fixed per-mesh
#: arrays dominate).
SLICING_PEAK_BYTES_PER_PAIR = 130

#: Peak memory of :func:`slicer.readers.read_off` per byte of the file (its text,
#: tokens and arrays): 24.4 measured with tracemalloc on spx.off, 16.2 on the
#: default mesh written as .off.
OFF_PEAK_BYTES_PER_FILE_BYTE = 25

#: Working memory of a streamed window (:mod:`slicer.renderers.stream`) per cut
#: tet-plane pair: the slicing peak with the window's stack (about 250 at 32
#: regions), the float32/uint32 arrays uploaded, the GL driver's copy of them
#: and llvmpipe's binning of the draw (about 125): measured with
#: ``python -m experiments.memory_probe``.
STREAM_BYTES_PER_PAIR = 400

#: ... and per tet of a window: its tets, tet edges and local edge ends as the
#: kernel takes them (intp) and the kernel's per-tet arrays (145 measured).
STREAM_BYTES_PER_TET = 160

#: A bricked streaming plan (:func:`slicer.renderers.stream.plan_stream`) sizes windows
#: by the tets of the bricks whose z-regions include each plane, an upper bound
#: of the cut pairs (2-3.5x them at 256 tets a brick, measured on the default
#: mesh and Blunt fin). Where that bound puts the whole frame within this factor of
#: the budget, whether to stream at all is decided by the exact per-tet plan.
STREAM_BRICK_SLACK = 4

#: ``--memory-budget auto``: this share of the memory available, but no more
#: than :data:`STREAM_AUTO_MESH_FACTOR` times the mesh's own arrays (at least
#: :data:`STREAM_AUTO_FLOOR`), so that a streamed frame stays within a constant
#: factor of the mesh.
STREAM_AUTO_FRACTION = 0.25
STREAM_AUTO_MESH_FACTOR = 0.4
STREAM_AUTO_FLOOR = 512_000_000

#: Most tet-plane pairs one streamed render slices (about 1.3 TB of slices,
#: hours here): more is refused with the ways out.
STREAM_MAX_PAIRS = 20_000_000_000

#: Progress bars (tqdm, on stderr) appear for steps that take longer than this.
PROGRESS_DELAY_S = 2.0

#: Host bytes per pixel of one GL frame: the float32 RGBA renderbuffer (llvmpipe
#: keeps it in host memory), the read-back bytes and the flipped float32 copy.
FRAME_BYTES_PER_PIXEL = 48

#: Rows per block when projecting points into view space. One large
#: ``(n, 3) @ (3, 3)`` product is multithreaded by OpenBLAS and can stall on a
#: busy machine by two orders of magnitude (``docs/performance.md``).
PROJECT_BLOCK = 8192

#: The toolkit's version (``slicer.__version__``; recorded in a store's provenance).
VERSION = "0.1.0"
