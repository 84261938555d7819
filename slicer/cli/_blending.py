"""``--blending`` and ``--shade`` (with pyvista's lighting options) for ``slicer
render`` and ``slicer reference`` (``docs/optics.md`` sections 8 and 9)."""

from __future__ import annotations

from ..constants import BLEND_MODES, SHADE_AMBIENT, SHADE_DIFFUSE, SHADE_SPECULAR, \
    SHADE_SPECULAR_POWER

#: The lighting options' scene fields (``[light]`` keys).
LIGHT_FIELDS = ("ambient", "diffuse", "specular", "specular_power", "gradient_opacity")


def add_blending(p):
    """The options (each overrides the scene's ``[transfer] blending`` / ``[light]``)."""
    p.add_argument("--blending", metavar="MODE",
                   help=f"how samples along a ray combine (pyvista's blending): "
                        f"{' | '.join(BLEND_MODES)} (default composite)")
    g = p.add_argument_group("shading (pyvista's shade=True: Phong with a headlight, "
                             "the exact gradient of each tet)")
    g.add_argument("--shade", action="store_true", default=None,
                   help="light the volume (composite only)")
    for name, default, what in (("ambient", SHADE_AMBIENT, "ambient coefficient in [0, 1]"),
                                ("diffuse", SHADE_DIFFUSE, "diffuse coefficient in [0, 1]"),
                                ("specular", SHADE_SPECULAR, "specular coefficient in [0, 1]"),
                                ("specular_power", SHADE_SPECULAR_POWER,
                                 "specular exponent in [0, 128]")):
        g.add_argument("--" + name.replace("_", "-"), type=float, metavar="K",
                       help=f"{what} (default {default:g})")
    g.add_argument("--gradient-opacity", type=float, metavar="G",
                   help="scale the opacity by min(1, |grad t| / G) (VTK's gradient opacity; "
                        "t the normalised scalar, per world unit)")


def overrides(args) -> dict:
    """Scene entries of the options given (for :meth:`Scene.override`), each checked:
    one line for a bad mode or an out-of-range lighting value."""
    from ..renderers.blending import check_blending, check_lighting
    out = {"blending": getattr(args, "blending", None), "shade": getattr(args, "shade", None)}
    if out["blending"] is not None:
        check_blending(out["blending"])
    values = {k: getattr(args, k, None) for k in LIGHT_FIELDS}
    if any(v is not None for v in values.values()):
        check_lighting(**values, prefix="--")
    return dict(out, **values)


def options(scene) -> tuple:
    """``(blending, lighting)`` of the merged scene (one line for ``--shade`` with
    a non-composite mode)."""
    from ..renderers.variants import variant_options
    return variant_options(scene, prefix="--")
