"""sRGB transfer functions (IEC 61966-2-1), exact piecewise form, in NumPy."""

from __future__ import annotations

import numpy as np

# The standard's own breakpoints: 0.04045 in encoded values maps to 0.0031308 linear.
_ENCODED_KNEE = 0.04045
_LINEAR_KNEE = 0.0031308


def srgb_to_linear(encoded) -> np.ndarray:
    """Decode sRGB-encoded values to linear light (the sRGB EOTF).

    Parameters
    ----------
    encoded : array_like, any shape, values nominally in [0, 1].

    Returns
    -------
    np.ndarray, same shape, float64.
    """
    c = np.asarray(encoded, dtype=np.float64)
    # np.maximum keeps the unused branch of np.where free of NaN for negative input.
    return np.where(c <= _ENCODED_KNEE, c / 12.92, ((np.maximum(c, _ENCODED_KNEE) + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear) -> np.ndarray:
    """Encode linear light to sRGB (the inverse of `srgb_to_linear`).

    Parameters
    ----------
    linear : array_like, any shape, values nominally in [0, 1].

    Returns
    -------
    np.ndarray, same shape, float64.
    """
    lin = np.asarray(linear, dtype=np.float64)
    return np.where(lin <= _LINEAR_KNEE, lin * 12.92, 1.055 * np.maximum(lin, _LINEAR_KNEE) ** (1.0 / 2.4) - 0.055)
