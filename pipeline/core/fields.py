"""Obstacle coupling terms: the Fajen steering field (12)-(14) and the Khatib potential (32), for
one obstacle and for a scene of several, sized and moving ones (``fajen_scene``, ``khatib_scene``).

Both take positions and velocities in Cartesian space, vectorised over any leading dimensions:
``x`` and ``xd`` of shape (..., d) with d = 2 or 3, the obstacle ``o`` of shape (d,) or (..., d),
and parameters that are scalars or broadcast against the leading dimensions. Positions are
in m, velocities in m/s; the result is the coupling term p of (23), shape (..., d). p enters (23)
beside tau^2 xi'', so it carries the coordinate's unit (m): gamma is then in s and eta in m^4.

Past the float range (a huge gamma or eta, or a diverged state) p comes out inf or NaN. Numpy's
floating-point warnings are silenced not here but by the caller, core.dmp.rollout, once for its
whole integration (an np.errstate per call would cost 5-10 % of a field evaluation); it reports the
non-finite coupling term as a DivergenceError at its step, as core.rollout_kernel does.
"""

from __future__ import annotations

import numpy as np

# Below this relative size |(o - x) x xd| counts as zero: o - x and xd are parallel.
_PARALLEL = 1e-12
# Below this relative size (|sin phi| < 1e-2), |a x xd|^2 from Lagrange's identity has lost too many
# digits to cancellation (its relative error is eps / sin^2 phi), so it is recomputed from the
# cross product itself, whose relative error is eps / |sin phi|.
_CANCELLATION = 1e-2


def _check_dims(x: np.ndarray, xd: np.ndarray | None, o: np.ndarray) -> None:
    d = x.shape[-1]
    if d not in (2, 3) or o.shape[-1:] != (d,) or (xd is not None and xd.shape != x.shape):
        shapes = f"x {x.shape}, o {o.shape}" + ("" if xd is None else f", xd {xd.shape}")
        raise ValueError(f"need x and xd of shape (..., d) and o of shape (d,), d in (2, 3); got {shapes}")


def fajen(
    x: np.ndarray, xd: np.ndarray, obstacle: np.ndarray, gamma: float, beta: float, *, cutoff: bool = False
) -> np.ndarray:
    """Fajen-Warren steering field, p = gamma R xd phi exp(-beta phi), eq. (12)-(14).

    R turns xd by pi/2 about r = (o - x) x xd (14). Since r is orthogonal to xd,
    R xd = r/|r| x xd = (xd (xd . a) - a |xd|^2) / |a x xd| with a = o - x: the component of -a
    orthogonal to the motion, scaled to |xd|. The path therefore turns away from the obstacle.

    phi (13) is computed as atan2(|a x xd|, a . xd), with |a x xd|^2 = |a|^2 |xd|^2 - (a . xd)^2
    (Lagrange's identity), which holds in 2-D and 3-D alike and is cheap for small batches. Near
    phi = 0 and phi = pi that difference cancels (at phi = pi - 1e-8 it is pure rounding, and p,
    which stays near gamma |xd| pi exp(-beta pi) there, came out halved), so where
    |sin phi| < 1e-2 |a x xd| is taken from the cross product instead.

    As printed, (12) acts for every phi in [0, pi], also once the obstacle is behind the motion;
    the field is then continuous in phi across pi/2. It is exactly zero where
      * r = 0, i.e. xd points straight at (phi = 0) or straight away from (phi = pi) the obstacle:
        the turning sense is undefined. At phi = 0, phi exp(-beta phi) -> 0, so p is continuous
        there; a perfectly straight demonstration aimed at the obstacle gets no steering;
      * xd = 0 or x = o, where phi is undefined;
      * with ``cutoff``, the obstacle is behind the motion, a . xd <= 0 (phi >= pi/2): steering
        then reacts only to what lies ahead, as in the dynamic potential of Park et al. (2008,
        Humanoids). This is not in eq. (12); at beta = 20/pi it changes p by 0.1 % of its peak,
        at beta ~ 2 it cuts p from about 45 % of its peak to 0 at pi/2.

    Parameters
    ----------
    x, xd : ndarray, shape (..., d)
    obstacle : ndarray, shape (d,) or (..., d)
    gamma : float or ndarray, shape (...)
        Strength, >= 0, s.
    beta : float or ndarray, shape (...)
        Angular decay, 1/rad, > 0.
    cutoff : bool
        Zero the field for phi >= pi/2 (see above); False is eq. (12) as printed.

    Returns
    -------
    ndarray, shape (..., d)
    """
    x = np.asarray(x, dtype=float)
    xd = np.asarray(xd, dtype=float)
    o = np.asarray(obstacle, dtype=float)
    _check_dims(x, xd, o)
    a = o - x
    along = (a * xd).sum(axis=-1)
    if cutoff and not (along > 0).any():  # every obstacle behind its motion: nothing to steer
        return np.zeros(np.broadcast_shapes(x.shape, o.shape))
    speed2 = (xd * xd).sum(axis=-1)
    scale2 = (a * a).sum(axis=-1) * speed2
    across2 = scale2 - along * along
    near = across2 < _CANCELLATION**2 * scale2
    if near.any():
        across2 = np.where(near, _cross_norm2(a, xd), across2)
    active = across2 > _PARALLEL**2 * scale2
    if cutoff:
        active &= along > 0
    across = np.sqrt(np.where(active, across2, 1.0))
    phi = np.arctan2(across, along)
    gain = np.where(active, gamma * phi * np.exp(-beta * phi) / across, 0.0)
    p = gain[..., None] * (xd * along[..., None] - a * speed2[..., None])
    if cutoff and not np.isfinite(p).all():
        # a row behind the motion is exactly 0, as it is when no row is ahead (the return above),
        # also where its unused direction overflowed (0 * inf is NaN): a row's field must not depend
        # on the other rows (core.rollout_kernel sees one row at a time)
        p = np.where((along > 0)[..., None], p, 0.0)
    return p


def _cross_norm2(a: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """|a x xd|^2 from the cross product, shape of the broadcast leading dimensions."""
    if a.shape[-1] == 2:
        c = a[..., 0] * xd[..., 1] - a[..., 1] * xd[..., 0]
        return c * c
    c = np.cross(a, xd)
    return (c * c).sum(axis=-1)


def khatib(x: np.ndarray, obstacle: np.ndarray, eta: float, rho0: float, radius: float = 0.0) -> np.ndarray:
    """Khatib's repulsive potential as a coupling term, p = -grad U of eq. (32).

    U = eta/2 (1/rho - 1/rho0)^2 for rho <= rho0 and 0 beyond, rho the distance to the obstacle's
    surface, |x - o| - radius (Khatib 1986 measures it to the nearest point of the obstacle). So
    p = eta (1/rho - 1/rho0) / rho^2 (x - o) / |x - o| inside rho0 and exactly 0 outside; for a
    point (radius 0) that is eta (1/rho - 1/rho0) (x - o) / rho^3, evaluated as written. On or
    inside the surface (rho <= 0) U is undefined and p is set to 0, as at x = o for a point: a
    rollout there has collided, which the metrics count.

    Parameters
    ----------
    x : ndarray, shape (..., d)
    obstacle : ndarray, shape (d,) or (..., d)
    eta : float or ndarray, shape (...)
        Gain, >= 0, m^4.
    rho0 : float or ndarray, shape (...)
        Threshold distance, m, > 0.
    radius : float or ndarray, shape (...)
        The obstacle's radius, m, >= 0.

    Returns
    -------
    ndarray, shape (..., d)
    """
    x = np.asarray(x, dtype=float)
    o = np.asarray(obstacle, dtype=float)
    _check_dims(x, None, o)
    away = x - o
    centre = np.linalg.norm(away, axis=-1)
    rho = centre - radius
    inside = (rho <= rho0) & (rho > 0)
    safe = np.where(inside, rho, 1.0)
    # radius 0: the point form rho^3 exactly as eq. (32) was always evaluated here
    cube = np.where(np.asarray(radius) == 0, safe**3, safe**2 * np.where(inside, centre, 1.0))
    gain = np.where(inside, eta * (1.0 / safe - 1.0 / rho0) / cube, 0.0)
    return gain[..., None] * away


def distance_factor(x: np.ndarray, centre: np.ndarray, radius, falloff: float) -> np.ndarray:
    """exp(-k d), d = max(|x - c| - r, 0) the distance to the obstacle's surface: how much a
    far obstacle may steer (issue 23). x (..., d), centre (..., d) m -> (...); k = falloff, 1/m."""
    gap = np.maximum(np.linalg.norm(np.asarray(x, dtype=float) - centre, axis=-1) - radius, 0.0)
    return np.exp(-falloff * gap)


def fajen_scene(
    x: np.ndarray,
    xd: np.ndarray,
    centres: np.ndarray,
    rates: np.ndarray,
    radii: np.ndarray,
    gamma,
    beta,
    *,
    falloff: float = 0.0,
    cutoff: bool = False,
) -> np.ndarray:
    """The Fajen field of a scene of M spheres, possibly moving: the sum of one term per obstacle.

    Summing the coupling terms of several obstacles is Hoffmann et al. (2009, ICRA), section IV.
    Each term is ``fajen`` with the steering angle taken towards the obstacle's centre and between
    (o - x) and the velocity relative to the obstacle, xd - od (Hoffmann et al.'s moving
    obstacles), and scaled by ``distance_factor`` of the surface distance, so that far obstacles
    stop steering. With falloff 0 the factor is 1 and skipped, so one static point is eq. (12)
    exactly, bit for bit.

    Parameters
    ----------
    x, xd : ndarray, shape (..., d)
        m, m/s.
    centres, rates : ndarray, shape (..., M, d) or (M, d)
        The obstacles' centres (m) and velocities (m/s) at this instant.
    radii : ndarray, shape (..., M) or (M,)
        m.
    gamma, beta
        As for ``fajen``.
    falloff : float
        k of the distance factor, 1/m, >= 0.
    cutoff : bool
        As for ``fajen``.

    Returns
    -------
    ndarray, shape (..., d)
    """
    centres = np.asarray(centres, dtype=float)
    rates = np.asarray(rates, dtype=float)
    radii = np.asarray(radii, dtype=float)
    total = None
    for m in range(centres.shape[-2]):
        p = fajen(x, xd - rates[..., m, :], centres[..., m, :], gamma, beta, cutoff=cutoff)
        if falloff:
            p = p * distance_factor(x, centres[..., m, :], radii[..., m], falloff)[..., None]
        total = p if total is None else total + p
    return total


def khatib_scene(
    x: np.ndarray, centres: np.ndarray, radii: np.ndarray, eta, rho0, *, falloff: float = 0.0
) -> np.ndarray:
    """Khatib's potential of a scene of M spheres: the sum of ``khatib`` over the obstacles at their
    current centres, each scaled by ``distance_factor`` (skipped at falloff 0). It depends on
    positions only, so a moving obstacle enters through its centre at this instant.

    x (..., d) m; centres (..., M, d) or (M, d) m; radii (..., M) or (M,) m -> (..., d).
    """
    centres = np.asarray(centres, dtype=float)
    radii = np.asarray(radii, dtype=float)
    total = None
    for m in range(centres.shape[-2]):
        p = khatib(x, centres[..., m, :], eta, rho0, radii[..., m])
        if falloff:
            p = p * distance_factor(x, centres[..., m, :], radii[..., m], falloff)[..., None]
        total = p if total is None else total + p
    return total
