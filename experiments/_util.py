"""Small helpers shared by the experiments."""

import numpy as np


def json_default(o):
    """``json.dump(..., default=json_default)``: NumPy scalars and arrays as plain
    numbers and lists; anything else as its ``str``."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
