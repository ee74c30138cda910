"""DEM of fines in a periodic box of fixed coarse spheres (numba).

Contact law (fine-fine and fine-coarse, frictionless): with overlap ``delta = r_i + r_j - |x_j - x_i|``
and unit normal ``n`` from j to i, the force on i is ``f_i = (k_n delta - c v_n) n`` with
``v_n = (v_i - v_j) . n`` and ``c = 2 zeta sqrt(k_n m_eff)``, ``m_eff = m_i m_j / (m_i + m_j)``
(``m_eff = m_i`` against a fixed coarse sphere).  ``f_j = -f_i`` (coarse spheres take the reaction
but do not move).  The dashpot is not clipped, so the coefficient of restitution of a binary
collision is exactly ``e = exp(-zeta pi / sqrt(1 - zeta^2))`` (see :func:`damping_ratio_from_restitution`).
Damping and body forces (gravity) are switched by flags and cost nothing when off.

Integration: velocity Verlet (kick - drift - force - kick); damping is evaluated with the half-step
velocity, the usual explicit choice.  Critical time step (stated formula): the stiffest two-body
mode is a fine-fine pair of reduced mass ``m/2``, ``omega^2 = 2 k_n / m``; Verlet is stable for
``dt < 2 / omega (sqrt(1 + zeta^2) - zeta)``, hence

    dt_crit = sqrt(2 m_min / k_n) * (sqrt(1 + zeta^2) - zeta),    dt = dt_safety * dt_crit.

A fine pressed by several contacts at once has a higher frequency; the safety factor (typically
0.1-0.3) covers that.  Positions are kept wrapped in [0, L) (for the cell lists) and unwrapped
(for statistics); fines crossing the period re-enter on the other side.

Contact search: periodic cell lists (micro.cell_list) build Verlet pair lists with a skin; the
lists store the image vector of each pair at build time and are rebuilt when a fine has moved
more than skin/2, so a contact can never be missed; the per-step work is a loop over the pairs.
The cell-list-only path (``contact_forces``, every step) is kept as the reference.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numba import njit

from micro import cell_list


def damping_ratio_from_restitution(e: float) -> float:
    """Damping ratio zeta of the linear dashpot giving restitution coefficient ``e`` in (0, 1]."""
    if not (0.0 < e <= 1.0):
        raise ValueError(f"coefficient of restitution must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    le = math.log(e)
    return -le / math.sqrt(math.pi ** 2 + le ** 2)


def restitution_from_damping_ratio(zeta: float) -> float:
    """Closed-form restitution coefficient of the unclipped linear spring-dashpot (zeta < 1)."""
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"damping ratio must be in [0, 1), got {zeta}")
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta ** 2))


def critical_time_step(mass_min: float, stiffness: float, damping_ratio: float = 0.0) -> float:
    """dt_crit = sqrt(2 m_min / k_n) (sqrt(1 + zeta^2) - zeta), see module docstring."""
    if mass_min <= 0.0 or stiffness <= 0.0:
        raise ValueError("critical time step needs positive mass and stiffness")
    z = damping_ratio
    return math.sqrt(2.0 * mass_min / stiffness) * (math.sqrt(1.0 + z * z) - z)


@njit(cache=True)
def wrap_positions(pos, box):
    """Wrap positions (P,3) into [0, L) in place."""
    for i in range(pos.shape[0]):
        for d in range(3):
            L = box[d]
            x = pos[i, d]
            if x >= L or x < 0.0:
                x = x - L * math.floor(x / L)
                if x >= L:
                    x -= L
                if x < 0.0:
                    x = 0.0
                pos[i, d] = x


@njit(cache=True)
def contact_forces(pos, vel, rad, mass, box,
                   fn, fk, fstart, forder, fcell,
                   cpos, crad, cn, ck, cstart, corder,
                   kn, zeta, force, creact, want_react):
    """Contact forces on fines into ``force`` (F,3) (overwritten); returns the number of contacts.

    ``fn, fk, fstart, forder, fcell``: fine cell list (built on the current ``pos``);
    ``cn, ck, cstart, corder``: static coarse cell list.  If ``want_react`` the reactions on the
    coarse spheres are accumulated into ``creact`` (Nc,3) (zeroed here).
    """
    F = pos.shape[0]
    damp = zeta > 0.0
    for i in range(F):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        force[i, 2] = 0.0
    if want_react:
        for a in range(creact.shape[0]):
            creact[a, 0] = 0.0
            creact[a, 1] = 0.0
            creact[a, 2] = 0.0
    ncont = 0
    nx, ny, nz = fn[0], fn[1], fn[2]
    mx, my, mz = cn[0], cn[1], cn[2]
    cwx, cwy, cwz = mx / box[0], my / box[1], mz / box[2]
    fwx, fwy, fwz = nx / box[0], ny / box[1], nz / box[2]
    for i in range(F):
        xi0 = pos[i, 0]
        xi1 = pos[i, 1]
        xi2 = pos[i, 2]
        ri = rad[i]
        # ---- fine-fine, pairs j > i only (each pair once, exact action-reaction)
        cx = cell_list.cell_coord(xi0, fwx, nx)
        cy = cell_list.cell_coord(xi1, fwy, ny)
        cz = cell_list.cell_coord(xi2, fwz, nz)
        for ox in range(-fk[0], fk[0] + 1):
            wx, sx = cell_list.wrap_index(cx + ox, nx)
            for oy in range(-fk[1], fk[1] + 1):
                wy, sy = cell_list.wrap_index(cy + oy, ny)
                for oz in range(-fk[2], fk[2] + 1):
                    wz, sz = cell_list.wrap_index(cz + oz, nz)
                    cc = (wx * ny + wy) * nz + wz
                    for a in range(fstart[cc], fstart[cc + 1]):
                        j = forder[a]
                        if j <= i:
                            continue
                        dx = xi0 - (pos[j, 0] + sx * box[0])
                        dy = xi1 - (pos[j, 1] + sy * box[1])
                        dz = xi2 - (pos[j, 2] + sz * box[2])
                        rs = ri + rad[j]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 >= rs * rs or d2 == 0.0:
                            continue
                        d = math.sqrt(d2)
                        nxv = dx / d
                        nyv = dy / d
                        nzv = dz / d
                        f = kn * (rs - d)
                        if damp:
                            vn = ((vel[i, 0] - vel[j, 0]) * nxv + (vel[i, 1] - vel[j, 1]) * nyv
                                  + (vel[i, 2] - vel[j, 2]) * nzv)
                            meff = mass[i] * mass[j] / (mass[i] + mass[j])
                            f -= 2.0 * zeta * math.sqrt(kn * meff) * vn
                        force[i, 0] += f * nxv
                        force[i, 1] += f * nyv
                        force[i, 2] += f * nzv
                        force[j, 0] -= f * nxv
                        force[j, 1] -= f * nyv
                        force[j, 2] -= f * nzv
                        ncont += 1
        # ---- fine-coarse through the static coarse grid
        qx = cell_list.cell_coord(xi0, cwx, mx)
        qy = cell_list.cell_coord(xi1, cwy, my)
        qz = cell_list.cell_coord(xi2, cwz, mz)
        for ox in range(-ck[0], ck[0] + 1):
            wx, sx = cell_list.wrap_index(qx + ox, mx)
            for oy in range(-ck[1], ck[1] + 1):
                wy, sy = cell_list.wrap_index(qy + oy, my)
                for oz in range(-ck[2], ck[2] + 1):
                    wz, sz = cell_list.wrap_index(qz + oz, mz)
                    cc = (wx * my + wy) * mz + wz
                    for a in range(cstart[cc], cstart[cc + 1]):
                        j = corder[a]
                        dx = xi0 - (cpos[j, 0] + sx * box[0])
                        dy = xi1 - (cpos[j, 1] + sy * box[1])
                        dz = xi2 - (cpos[j, 2] + sz * box[2])
                        rs = ri + crad[j]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 >= rs * rs or d2 == 0.0:
                            continue
                        d = math.sqrt(d2)
                        nxv = dx / d
                        nyv = dy / d
                        nzv = dz / d
                        f = kn * (rs - d)
                        if damp:
                            vn = vel[i, 0] * nxv + vel[i, 1] * nyv + vel[i, 2] * nzv
                            f -= 2.0 * zeta * math.sqrt(kn * mass[i]) * vn
                        force[i, 0] += f * nxv
                        force[i, 1] += f * nyv
                        force[i, 2] += f * nzv
                        if want_react:
                            creact[j, 0] -= f * nxv
                            creact[j, 1] -= f * nyv
                            creact[j, 2] -= f * nzv
                        ncont += 1
    return ncont


@njit(cache=True)
def elastic_energy(pos, rad, box, fn, fk, fstart, forder, fcell,
                   cpos, crad, cn, ck, cstart, corder, kn):
    """Elastic energy sum 0.5 k_n delta^2 over fine-fine and fine-coarse contacts [J]."""
    F = pos.shape[0]
    e = 0.0
    nx, ny, nz = fn[0], fn[1], fn[2]
    mx, my, mz = cn[0], cn[1], cn[2]
    cwx, cwy, cwz = mx / box[0], my / box[1], mz / box[2]
    fwx, fwy, fwz = nx / box[0], ny / box[1], nz / box[2]
    for i in range(F):
        cx = cell_list.cell_coord(pos[i, 0], fwx, nx)
        cy = cell_list.cell_coord(pos[i, 1], fwy, ny)
        cz = cell_list.cell_coord(pos[i, 2], fwz, nz)
        for ox in range(-fk[0], fk[0] + 1):
            wx, sx = cell_list.wrap_index(cx + ox, nx)
            for oy in range(-fk[1], fk[1] + 1):
                wy, sy = cell_list.wrap_index(cy + oy, ny)
                for oz in range(-fk[2], fk[2] + 1):
                    wz, sz = cell_list.wrap_index(cz + oz, nz)
                    cc = (wx * ny + wy) * nz + wz
                    for a in range(fstart[cc], fstart[cc + 1]):
                        j = forder[a]
                        if j <= i:
                            continue
                        dx = pos[i, 0] - (pos[j, 0] + sx * box[0])
                        dy = pos[i, 1] - (pos[j, 1] + sy * box[1])
                        dz = pos[i, 2] - (pos[j, 2] + sz * box[2])
                        rs = rad[i] + rad[j]
                        d = math.sqrt(dx * dx + dy * dy + dz * dz)
                        if d < rs:
                            e += 0.5 * kn * (rs - d) ** 2
        qx = cell_list.cell_coord(pos[i, 0], cwx, mx)
        qy = cell_list.cell_coord(pos[i, 1], cwy, my)
        qz = cell_list.cell_coord(pos[i, 2], cwz, mz)
        for ox in range(-ck[0], ck[0] + 1):
            wx, sx = cell_list.wrap_index(qx + ox, mx)
            for oy in range(-ck[1], ck[1] + 1):
                wy, sy = cell_list.wrap_index(qy + oy, my)
                for oz in range(-ck[2], ck[2] + 1):
                    wz, sz = cell_list.wrap_index(qz + oz, mz)
                    cc = (wx * my + wy) * mz + wz
                    for a in range(cstart[cc], cstart[cc + 1]):
                        j = corder[a]
                        dx = pos[i, 0] - (cpos[j, 0] + sx * box[0])
                        dy = pos[i, 1] - (cpos[j, 1] + sy * box[1])
                        dz = pos[i, 2] - (cpos[j, 2] + sz * box[2])
                        rs = rad[i] + crad[j]
                        d = math.sqrt(dx * dx + dy * dy + dz * dz)
                        if d < rs:
                            e += 0.5 * kn * (rs - d) ** 2
    return e


@njit(cache=True)
def kick(vel, force, ext, has_ext, inv_mass, half_dt):
    """v += half_dt * (force + ext) / m for every fine (ext used only if has_ext)."""
    for i in range(vel.shape[0]):
        w = half_dt * inv_mass[i]
        if has_ext:
            vel[i, 0] += w * (force[i, 0] + ext[i, 0])
            vel[i, 1] += w * (force[i, 1] + ext[i, 1])
            vel[i, 2] += w * (force[i, 2] + ext[i, 2])
        else:
            vel[i, 0] += w * force[i, 0]
            vel[i, 1] += w * force[i, 1]
            vel[i, 2] += w * force[i, 2]


@njit(cache=True)
def drift(pos, upos, vel, dt, box, frozen, has_frozen):
    """x += dt v on wrapped and unwrapped positions, then wrap; ``frozen`` fines do not move."""
    for i in range(pos.shape[0]):
        if has_frozen and frozen[i]:
            continue
        for d in range(3):
            dx = dt * vel[i, d]
            upos[i, d] += dx
            x = pos[i, d] + dx
            L = box[d]
            if x >= L:
                x -= L
                if x >= L:
                    x = x - L * math.floor(x / L)
            elif x < 0.0:
                x += L
                if x < 0.0:
                    x = x - L * math.floor(x / L)
                if x >= L:  # -tiny + L rounds to L
                    x = 0.0
            pos[i, d] = x


@njit(cache=True)
def zero_frozen(vel, frozen):
    """Zero the velocity of frozen fines."""
    for i in range(vel.shape[0]):
        if frozen[i]:
            vel[i, 0] = 0.0
            vel[i, 1] = 0.0
            vel[i, 2] = 0.0


# ------------------------------------------------------------------------------ Verlet lists
@njit(cache=True)
def build_pairs(pos, rad, box, fn, fk, fstart, forder, fcell, cpos, crad, cn, ck, cstart, corder,
                skin, ff_i, ff_j, ff_vec, fc_i, fc_j, fc_vec):
    """Verlet pair lists: fine-fine pairs (i < j) and fine-coarse pairs closer than the contact
    distance plus ``skin``, from cell lists built with cutoffs enlarged by the skin.  For each pair
    the image vector x_j + s L - x_i at build time is stored, so that later the contact vector is
    that plus the change of unwrapped displacement (robust to wrapping).  Returns (n_ff, n_fc);
    -1 in place of a count when the preallocated capacity is exceeded."""
    F = pos.shape[0]
    nx, ny, nz = fn[0], fn[1], fn[2]
    mx, my, mz = cn[0], cn[1], cn[2]
    cwx, cwy, cwz = mx / box[0], my / box[1], mz / box[2]
    fwx, fwy, fwz = nx / box[0], ny / box[1], nz / box[2]
    nff = 0
    nfc = 0
    cap_ff = ff_i.shape[0]
    cap_fc = fc_i.shape[0]
    for i in range(F):
        xi0 = pos[i, 0]
        xi1 = pos[i, 1]
        xi2 = pos[i, 2]
        cx = cell_list.cell_coord(xi0, fwx, nx)
        cy = cell_list.cell_coord(xi1, fwy, ny)
        cz = cell_list.cell_coord(xi2, fwz, nz)
        for ox in range(-fk[0], fk[0] + 1):
            wx, sx = cell_list.wrap_index(cx + ox, nx)
            for oy in range(-fk[1], fk[1] + 1):
                wy, sy = cell_list.wrap_index(cy + oy, ny)
                for oz in range(-fk[2], fk[2] + 1):
                    wz, sz = cell_list.wrap_index(cz + oz, nz)
                    cc = (wx * ny + wy) * nz + wz
                    for a in range(fstart[cc], fstart[cc + 1]):
                        j = forder[a]
                        if j <= i:
                            continue
                        dx = pos[j, 0] + sx * box[0] - xi0
                        dy = pos[j, 1] + sy * box[1] - xi1
                        dz = pos[j, 2] + sz * box[2] - xi2
                        rs = rad[i] + rad[j] + skin
                        if dx * dx + dy * dy + dz * dz < rs * rs:
                            if nff >= cap_ff:
                                return -1, 0
                            ff_i[nff] = i
                            ff_j[nff] = j
                            ff_vec[nff, 0] = dx
                            ff_vec[nff, 1] = dy
                            ff_vec[nff, 2] = dz
                            nff += 1
        qx = cell_list.cell_coord(xi0, cwx, mx)
        qy = cell_list.cell_coord(xi1, cwy, my)
        qz = cell_list.cell_coord(xi2, cwz, mz)
        for ox in range(-ck[0], ck[0] + 1):
            wx, sx = cell_list.wrap_index(qx + ox, mx)
            for oy in range(-ck[1], ck[1] + 1):
                wy, sy = cell_list.wrap_index(qy + oy, my)
                for oz in range(-ck[2], ck[2] + 1):
                    wz, sz = cell_list.wrap_index(qz + oz, mz)
                    cc = (wx * my + wy) * mz + wz
                    for a in range(cstart[cc], cstart[cc + 1]):
                        j = corder[a]
                        dx = cpos[j, 0] + sx * box[0] - xi0
                        dy = cpos[j, 1] + sy * box[1] - xi1
                        dz = cpos[j, 2] + sz * box[2] - xi2
                        rs = rad[i] + crad[j] + skin
                        if dx * dx + dy * dy + dz * dz < rs * rs:
                            if nfc >= cap_fc:
                                return 0, -1
                            fc_i[nfc] = i
                            fc_j[nfc] = j
                            fc_vec[nfc, 0] = dx
                            fc_vec[nfc, 1] = dy
                            fc_vec[nfc, 2] = dz
                            nfc += 1
    return nff, nfc


@njit(cache=True)
def pair_forces(upos, upos_b, vel, rad, mass, crad, ff_i, ff_j, ff_vec, nff, fc_i, fc_j, fc_vec,
                nfc, kn, zeta, force):
    """Contact forces from the Verlet lists (same law as :func:`contact_forces`) into ``force``
    (overwritten); ``upos_b``: unwrapped positions when the lists were built.  Returns the
    number of contacts."""
    F = upos.shape[0]
    damp = zeta > 0.0
    for i in range(F):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        force[i, 2] = 0.0
    ncont = 0
    for p in range(nff):
        i = ff_i[p]
        j = ff_j[p]
        # vector from j to i = -(x_j - x_i)
        dx = -(ff_vec[p, 0] + (upos[j, 0] - upos_b[j, 0]) - (upos[i, 0] - upos_b[i, 0]))
        dy = -(ff_vec[p, 1] + (upos[j, 1] - upos_b[j, 1]) - (upos[i, 1] - upos_b[i, 1]))
        dz = -(ff_vec[p, 2] + (upos[j, 2] - upos_b[j, 2]) - (upos[i, 2] - upos_b[i, 2]))
        rs = rad[i] + rad[j]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rs * rs or d2 == 0.0:
            continue
        d = math.sqrt(d2)
        nxv = dx / d
        nyv = dy / d
        nzv = dz / d
        f = kn * (rs - d)
        if damp:
            vn = ((vel[i, 0] - vel[j, 0]) * nxv + (vel[i, 1] - vel[j, 1]) * nyv
                  + (vel[i, 2] - vel[j, 2]) * nzv)
            meff = mass[i] * mass[j] / (mass[i] + mass[j])
            f -= 2.0 * zeta * math.sqrt(kn * meff) * vn
        force[i, 0] += f * nxv
        force[i, 1] += f * nyv
        force[i, 2] += f * nzv
        force[j, 0] -= f * nxv
        force[j, 1] -= f * nyv
        force[j, 2] -= f * nzv
        ncont += 1
    for p in range(nfc):
        i = fc_i[p]
        j = fc_j[p]
        dx = -(fc_vec[p, 0] - (upos[i, 0] - upos_b[i, 0]))
        dy = -(fc_vec[p, 1] - (upos[i, 1] - upos_b[i, 1]))
        dz = -(fc_vec[p, 2] - (upos[i, 2] - upos_b[i, 2]))
        rs = rad[i] + crad[j]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rs * rs or d2 == 0.0:
            continue
        d = math.sqrt(d2)
        nxv = dx / d
        nyv = dy / d
        nzv = dz / d
        f = kn * (rs - d)
        if damp:
            vn = vel[i, 0] * nxv + vel[i, 1] * nyv + vel[i, 2] * nzv
            f -= 2.0 * zeta * math.sqrt(kn * mass[i]) * vn
        force[i, 0] += f * nxv
        force[i, 1] += f * nyv
        force[i, 2] += f * nzv
        ncont += 1
    return ncont


@njit(cache=True)
def max_displacement2(upos, upos_b):
    """Largest squared displacement since the lists were built."""
    m = 0.0
    for i in range(upos.shape[0]):
        d2 = ((upos[i, 0] - upos_b[i, 0]) ** 2 + (upos[i, 1] - upos_b[i, 1]) ** 2
              + (upos[i, 2] - upos_b[i, 2]) ** 2)
        if d2 > m:
            m = d2
    return m


@njit(cache=True)
def update_pairs_and_forces(pos, upos, vel, rad, mass, box, fn, fk, fstart, forder, fcell,
                            cpos, crad, cn, ck, cstart, corder, kn, zeta, force, skin, upos_b,
                            ff_i, ff_j, ff_vec, fc_i, fc_j, fc_vec, counts, force_rebuild):
    """Rebuild the Verlet lists if a fine moved more than skin/2 since the last build (or if
    ``force_rebuild``), then compute the contact forces into ``force``.

    ``counts`` (4,) int64 in/out: [n_ff, n_fc, n_rebuilds, n_contacts].  Returns False when a
    list overflowed its capacity (nothing else changed: enlarge and call again with
    ``force_rebuild``)."""
    if force_rebuild or max_displacement2(upos, upos_b) > 0.25 * skin * skin:
        cell_list.build(pos, box, fn, fstart, forder, fcell)
        nff, nfc = build_pairs(pos, rad, box, fn, fk, fstart, forder, fcell, cpos, crad, cn, ck,
                               cstart, corder, skin, ff_i, ff_j, ff_vec, fc_i, fc_j, fc_vec)
        if nff < 0 or nfc < 0:
            counts[0] = nff
            counts[1] = nfc
            return False
        counts[0] = nff
        counts[1] = nfc
        counts[2] += 1
        for i in range(upos.shape[0]):
            for d in range(3):
                upos_b[i, d] = upos[i, d]
    counts[3] = pair_forces(upos, upos_b, vel, rad, mass, crad, ff_i, ff_j, ff_vec, counts[0],
                            fc_i, fc_j, fc_vec, counts[1], kn, zeta, force)
    return True


@njit(cache=True)
def run_steps_verlet(n_steps, dt, pos, upos, vel, force, rad, mass, inv_mass, box,
                     fn, fk, fstart, forder, fcell, cpos, crad, cn, ck, cstart, corder,
                     kn, zeta, body, has_body, frozen, has_frozen,
                     skin, upos_b, ff_i, ff_j, ff_vec, fc_i, fc_j, fc_vec, counts):
    """Velocity-Verlet steps of the dry DEM with Verlet lists (see :func:`update_pairs_and_forces`).

    Returns (steps completed, overflow).  On overflow the last step stopped after its drift:
    the caller enlarges the lists, calls :func:`update_pairs_and_forces` with ``force_rebuild``
    and finishes the step with the second kick."""
    half = 0.5 * dt
    for s in range(n_steps):
        kick(vel, force, body, has_body, inv_mass, half)
        if has_frozen:
            zero_frozen(vel, frozen)
        drift(pos, upos, vel, dt, box, frozen, has_frozen)
        ok = update_pairs_and_forces(pos, upos, vel, rad, mass, box, fn, fk, fstart, forder, fcell,
                                     cpos, crad, cn, ck, cstart, corder, kn, zeta, force, skin,
                                     upos_b, ff_i, ff_j, ff_vec, fc_i, fc_j, fc_vec, counts, False)
        if not ok:
            return s, True
        kick(vel, force, body, has_body, inv_mass, half)
        if has_frozen:
            zero_frozen(vel, frozen)
    return n_steps, False


@njit(cache=True)
def run_steps(n_steps, dt, pos, upos, vel, force, rad, mass, inv_mass, box,
              fn, fk, fstart, forder, fcell,
              cpos, crad, cn, ck, cstart, corder,
              kn, zeta, body, has_body, frozen, has_frozen, creact):
    """Advance ``n_steps`` velocity-Verlet steps of the dry DEM (no fluid).

    On entry ``force`` must hold the contact forces of the current state (see :meth:`Dem.init_forces`);
    on exit it holds those of the final state.  Returns the number of contacts of the last step.
    """
    half = 0.5 * dt
    ncont = 0
    for s in range(n_steps):
        kick(vel, force, body, has_body, inv_mass, half)
        if has_frozen:
            zero_frozen(vel, frozen)
        drift(pos, upos, vel, dt, box, frozen, has_frozen)
        cell_list.build(pos, box, fn, fstart, forder, fcell)
        ncont = contact_forces(pos, vel, rad, mass, box, fn, fk, fstart, forder, fcell,
                               cpos, crad, cn, ck, cstart, corder, kn, zeta, force, creact, False)
        kick(vel, force, body, has_body, inv_mass, half)
        if has_frozen:
            zero_frozen(vel, frozen)
    return ncont


@dataclass(frozen=True)
class ContactLaw:
    """Linear normal contact: stiffness k_n [N/m], damping ratio zeta [-] (0 = elastic)."""
    stiffness: float
    damping_ratio: float = 0.0

    def __post_init__(self):
        if not self.stiffness > 0.0:
            raise ValueError(f"contact stiffness must be > 0, got {self.stiffness}")
        if not (0.0 <= self.damping_ratio < 1.0):
            raise ValueError(f"damping ratio must be in [0, 1), got {self.damping_ratio}")


class Dem:
    """State and preallocated work arrays of the fines DEM in a box of fixed coarse spheres.

    Arrays (SI): ``pos`` (F,3) wrapped in [0, L), ``upos`` (F,3) unwrapped, ``vel`` (F,3),
    ``force`` (F,3) contact forces of the current state, ``rad``, ``mass`` (F,).
    ``body`` (F,3) is a constant body force (e.g. buoyant weight), used when ``has_body``.
    Contacts are found through Verlet pair lists with a ``skin`` [m] (default 0.3 r_f), rebuilt
    from the cell lists when a fine moved more than skin/2 (``verlet=False``: cell lists every
    step, the reference path).
    """

    def __init__(self, fine_pos, fine_rad, coarse_pos, coarse_rad, box, fine_density: float,
                 law: ContactLaw, *, body_force=None, fine_vel=None, skin: float | None = None,
                 verlet: bool = True):
        self.box = np.ascontiguousarray(box, dtype=np.float64).reshape(3)
        self.pos = np.ascontiguousarray(fine_pos, dtype=np.float64).reshape(-1, 3).copy()
        wrap_positions(self.pos, self.box)
        self.upos = self.pos.copy()
        F = self.pos.shape[0]
        self.rad = np.ascontiguousarray(fine_rad, dtype=np.float64).reshape(F).copy()
        self.mass = fine_density * 4.0 / 3.0 * np.pi * self.rad ** 3
        self.inv_mass = 1.0 / self.mass
        self.vel = (np.zeros((F, 3)) if fine_vel is None
                    else np.ascontiguousarray(fine_vel, dtype=np.float64).reshape(F, 3).copy())
        self.force = np.zeros((F, 3))
        self.law = law
        self.cpos = np.ascontiguousarray(coarse_pos, dtype=np.float64).reshape(-1, 3).copy()
        wrap_positions(self.cpos, self.box)
        self.crad = np.ascontiguousarray(coarse_rad, dtype=np.float64).reshape(-1).copy()
        self.creact = np.zeros((self.cpos.shape[0], 3))
        rf = float(self.rad.max()) if F else 1.0
        rc = float(self.crad.max()) if self.crad.size else 0.0
        self.skin = 0.3 * rf if skin is None else float(skin)
        if self.skin < 0:
            raise ValueError("Verlet skin must be >= 0")
        self.verlet = bool(verlet)
        self.fn, self.fk = cell_list.grid_shape(self.box, 2.0 * rf + self.skin)
        self.fstart, self.forder, self.fcell = cell_list.allocate(F, self.fn)
        self.cn, self.ck = cell_list.grid_shape(self.box, rf + max(rc, rf) + self.skin)
        self.cstart, self.corder, ccell = cell_list.allocate(self.cpos.shape[0], self.cn)
        if self.cpos.shape[0]:
            cell_list.build(self.cpos, self.box, self.cn, self.cstart, self.corder, ccell)
        if body_force is None:
            self.body = np.zeros((F, 3))
            self.has_body = False
        else:
            self.body = np.ascontiguousarray(np.broadcast_to(body_force, (F, 3)), dtype=np.float64).copy()
            self.has_body = bool(np.any(self.body != 0.0))
        self.frozen = np.zeros(F, dtype=np.bool_)
        self.has_frozen = False
        self.n_contacts = 0
        self._alloc_pairs(max(1024, 8 * F), max(1024, 8 * F))
        self.pair_counts = np.zeros(4, dtype=np.int64)  # n_ff, n_fc, n_rebuilds, n_contacts
        self.upos_b = self.upos.copy()
        self._stale = True
        self.init_forces()

    def _alloc_pairs(self, cap_ff: int, cap_fc: int) -> None:
        self.ff_i = np.zeros(cap_ff, dtype=np.int64)
        self.ff_j = np.zeros(cap_ff, dtype=np.int64)
        self.ff_vec = np.zeros((cap_ff, 3))
        self.fc_i = np.zeros(cap_fc, dtype=np.int64)
        self.fc_j = np.zeros(cap_fc, dtype=np.int64)
        self.fc_vec = np.zeros((cap_fc, 3))

    def _grow(self) -> None:
        c = self.pair_counts
        self._alloc_pairs(2 * self.ff_i.shape[0] if c[0] < 0 else self.ff_i.shape[0],
                          2 * self.fc_i.shape[0] if c[1] < 0 else self.fc_i.shape[0])

    def step_forces(self) -> int:
        """Contact forces of the current state into ``force`` (Verlet lists, rebuilt when needed;
        cell lists when ``verlet`` is False); returns the number of contacts."""
        if not self.verlet:
            return self.init_forces()
        while not update_pairs_and_forces(
                self.pos, self.upos, self.vel, self.rad, self.mass, self.box, self.fn, self.fk,
                self.fstart, self.forder, self.fcell, self.cpos, self.crad, self.cn, self.ck,
                self.cstart, self.corder, self.law.stiffness, self.law.damping_ratio, self.force,
                self.skin, self.upos_b, self.ff_i, self.ff_j, self.ff_vec, self.fc_i, self.fc_j,
                self.fc_vec, self.pair_counts, self._stale):
            self._grow()
            self._stale = True
        self._stale = False
        self.n_contacts = int(self.pair_counts[3])
        return self.n_contacts

    @property
    def n_fines(self) -> int:
        return self.pos.shape[0]

    def freeze(self, index) -> None:
        """Hold the given fines fixed (velocity zero, positions unchanged)."""
        self.frozen[index] = True
        self.has_frozen = bool(self.frozen.any())
        self.vel[self.frozen] = 0.0

    def critical_time_step(self) -> float:
        """dt_crit of the module docstring for the lightest fine."""
        return critical_time_step(float(self.mass.min()), self.law.stiffness, self.law.damping_ratio)

    def init_forces(self, want_react: bool = False) -> int:
        """Rebuild the fine cell list and recompute contact forces of the current state."""
        cell_list.build(self.pos, self.box, self.fn, self.fstart, self.forder, self.fcell)
        self.n_contacts = contact_forces(
            self.pos, self.vel, self.rad, self.mass, self.box,
            self.fn, self.fk, self.fstart, self.forder, self.fcell,
            self.cpos, self.crad, self.cn, self.ck, self.cstart, self.corder,
            self.law.stiffness, self.law.damping_ratio, self.force, self.creact, want_react)
        return self.n_contacts

    def run(self, n_steps: int, dt: float) -> int:
        """Advance ``n_steps`` dry steps (no fluid); returns the contact count of the last step."""
        if self.verlet:
            left = int(n_steps)
            if self._stale and left > 0:  # first use: lists from the current state
                self.step_forces()
            while left > 0:
                done, overflow = run_steps_verlet(
                    left, float(dt), self.pos, self.upos, self.vel, self.force, self.rad,
                    self.mass, self.inv_mass, self.box, self.fn, self.fk, self.fstart, self.forder,
                    self.fcell, self.cpos, self.crad, self.cn, self.ck, self.cstart, self.corder,
                    self.law.stiffness, self.law.damping_ratio, self.body, self.has_body,
                    self.frozen, self.has_frozen, self.skin, self.upos_b, self.ff_i, self.ff_j,
                    self.ff_vec, self.fc_i, self.fc_j, self.fc_vec, self.pair_counts)
                left -= done
                if overflow:  # finish the interrupted step with enlarged lists
                    self._grow()
                    self._stale = True
                    self.step_forces()
                    kick(self.vel, self.force, self.body, self.has_body, self.inv_mass, 0.5 * dt)
                    if self.has_frozen:
                        zero_frozen(self.vel, self.frozen)
                    left -= 1
            self.n_contacts = int(self.pair_counts[3])
            return self.n_contacts
        self.n_contacts = run_steps(
            int(n_steps), float(dt), self.pos, self.upos, self.vel, self.force, self.rad, self.mass,
            self.inv_mass, self.box, self.fn, self.fk, self.fstart, self.forder, self.fcell,
            self.cpos, self.crad, self.cn, self.ck, self.cstart, self.corder,
            self.law.stiffness, self.law.damping_ratio, self.body, self.has_body,
            self.frozen, self.has_frozen, self.creact)
        return self.n_contacts

    def kinetic_energy(self) -> float:
        return float(0.5 * np.sum(self.mass[:, None] * self.vel ** 2))

    def elastic_energy(self) -> float:
        cell_list.build(self.pos, self.box, self.fn, self.fstart, self.forder, self.fcell)
        return float(elastic_energy(self.pos, self.rad, self.box, self.fn, self.fk, self.fstart,
                                    self.forder, self.fcell, self.cpos, self.crad, self.cn, self.ck,
                                    self.cstart, self.corder, self.law.stiffness))

    def momentum(self) -> np.ndarray:
        return (self.mass[:, None] * self.vel).sum(axis=0)
