"""Seat, floor, steering wheel and three-point belt as smooth penalty elements computed in JAX.

No MuJoCo contacts: every element is a spring–damper on named body sites, with a smooth one-sided
contact (softplus of the penetration over a length ``eps``) so gradients stay clean, and the
forces enter the physics as ``xfrc_applied`` (force and moment about each body's centre of mass).
The elements and their numbers are data (``data/body/restraints.toml``, every number with its
source or marked a choice); the geometry is placed once from the occupant's reference posture.

Elements (model frame: x forward, y left, z up; the vehicle is the world):

* ``plane`` (seat pan, seat back and its side wings, floor): a one-sided plane through the sites'
  reference positions (moved back by ``offset`` against the normal: a gap); force n·(k·eps·softplus(d/eps) +
  c·max(−v·n, 0)·σ(d/eps)) with d the penetration, plus smooth Coulomb friction
  −μ·N·tanh(v_t / v_s) on the tangential velocity and, where ``kt_n_per_m`` is given, a tangential
  spring to the reference position while in contact (the cushion's shear: a smoothed friction
  alone lets a loaded contact creep at about v_s·F/(μN)).
* ``belt`` (lap and shoulder belt): a one-sided spring that resists forward motion of the sites
  beyond ``slack`` past their reference position along the belt's normal (x forward by default).
  A pre-tensioner (the scenario's, fired ``lead_s`` before the pulse onset as the reversible
  pre-tensioner of Ólafsdóttir et al. 2013, 200 ms before the deceleration) takes the slack out
  and adds its force to every belt row.
* ``tether`` (hands on the wheel; a passenger's hands on the thighs): a spring–damper holding a
  site at its reference position in the vehicle (``to`` absent) or at its reference offset from
  another body's site (``to``).

Limits: belts act along one direction per element (no webbing routing, no sliding over the
shoulder), the seat is rigid in the vehicle, the wheel does not rotate.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...errors import InputError
from ...resources import data_dir

__all__ = ["Element", "Restraints", "load_restraints", "place", "site_forces", "forces_to_xfrc", "KINDS"]

#: The shipped file's path inside the data folder.
RESTRAINTS_FILE = ("body", "restraints.toml")

KINDS = ("plane", "belt", "tether")
_KEYS = {"kind", "sites", "normal", "k_n_per_m", "c_n_s_per_m", "kt_n_per_m", "offset_m", "mu", "slack_m", "to",
         "occupants", "source"}


class Element(NamedTuple):
    """One penalty element as read from the data file (static configuration)."""

    name: str
    kind: str
    sites: tuple[str, ...]
    normal: tuple[float, float, float]
    k: float
    c: float
    offset: float = 0.0
    mu: float = 0.0
    slack: float = 0.0
    to: tuple[str, ...] = ()
    occupants: tuple[str, ...] = ("driver", "passenger")
    kt: float = 0.0


class Restraints(NamedTuple):
    """The placed elements as arrays over the used sites (a pytree; rows = element-site pairs)."""

    site: np.ndarray  # (r,) int: model site index acted on
    other: np.ndarray  # (r,) int: site of a tether's other end, −1 for the vehicle
    kind: np.ndarray  # (r,) int: index into KINDS
    origin: jnp.ndarray  # (r, 3): plane point, belt reference or tether anchor; a relative tether's offset [m]
    normal: jnp.ndarray  # (r, 3): unit normal (plane, belt), unused for tethers
    k: jnp.ndarray  # (r,) [N/m]
    c: jnp.ndarray  # (r,) [N s/m]
    mu: jnp.ndarray  # (r,)
    slack: jnp.ndarray  # (r,) [m]
    kt: jnp.ndarray  # (r,) tangential stiffness of planes [N/m]
    belt: np.ndarray  # (r,) bool: a belt row (its force is reported)


def _tuple3(where, v):
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v)):
        raise InputError(f"{where} must be a list of 3 numbers, got {v!r}")
    n = np.asarray(v, float)
    if not np.linalg.norm(n) > 0:
        raise InputError(f"{where} must not be zero")
    return tuple(float(x) for x in n / np.linalg.norm(n))


def load_restraints(path=None, occupant: str = "driver") -> tuple[Element, ...]:
    """The elements of ``occupant`` from a restraints TOML (default: the shipped one)."""
    if path is None:
        path = data_dir().joinpath(*RESTRAINTS_FILE)
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    out = []
    for name, t in data.get("element", {}).items():
        where = f"{path}: [element.{name}]"
        unknown = sorted(set(t) - _KEYS)
        if unknown:
            raise InputError(f"{where}: unknown key {unknown[0]!r}; valid: {', '.join(sorted(_KEYS))}")
        kind = t.get("kind")
        if kind not in KINDS:
            raise InputError(f"{where}: kind={kind!r}; valid: {', '.join(KINDS)}")
        if "source" not in t:
            raise InputError(f"{where}: every element needs a 'source' (a reference, or 'choice: why')")
        for key in ("k_n_per_m", "c_n_s_per_m"):
            v = t.get(key)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise InputError(f"{where}: {key}={v!r} must be a finite number >= 0")
        sites = t.get("sites")
        if not (isinstance(sites, list) and sites and all(isinstance(s, str) for s in sites)):
            raise InputError(f"{where}: sites={sites!r} must be a non-empty list of site names")
        occ = tuple(t.get("occupants", ["driver", "passenger"]))
        el = Element(name, kind, tuple(sites), _tuple3(f"{where} normal", t.get("normal", [1.0, 0.0, 0.0])),
                     float(t["k_n_per_m"]), float(t["c_n_s_per_m"]), float(t.get("offset_m", 0.0)),
                     float(t.get("mu", 0.0)), float(t.get("slack_m", 0.0)), tuple(t.get("to", ())), occ,
                     float(t.get("kt_n_per_m", 0.0)))
        if el.to and len(el.to) != len(el.sites):
            raise InputError(f"{where}: 'to' must name one site per site ({len(el.sites)})")
        if occupant in occ:
            out.append(el)
    if not out:
        raise InputError(f"{path}: no restraint element for occupant {occupant!r}")
    return tuple(out)


def place(elements, model, site_xpos) -> Restraints:
    """Put the elements on the occupant's reference posture (``site_xpos``: (nsite, 3), world; may
    be traced, so that each subject of a batch places them on its own posture)."""
    import mujoco  # deferred: MuJoCo, when a model is built

    def sid(name, where):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        if i < 0:
            raise InputError(f"restraint element {where}: the model has no site {name!r}")
        return i

    rows = []
    for el in elements:
        for j, s in enumerate(el.sites):
            i = sid(s, el.name)
            other = sid(el.to[j], el.name) if el.to else -1
            rows.append((i, other, KINDS.index(el.kind), np.asarray(el.normal), el.offset, el.k, el.c, el.mu, el.slack,
                         el.kt, el.kind == "belt"))
    cols = list(zip(*rows))
    site, other, kind = (np.array(c, np.int32) for c in cols[:3])
    normal, offset = np.stack(cols[3]), np.array(cols[4], float)
    pos = jnp.asarray(site_xpos)
    origin = pos[site] - jnp.asarray(offset[:, None] * normal)  # planes: shifted by the offset; others: 0
    origin = jnp.where(jnp.asarray(other >= 0)[:, None], pos[site] - pos[np.maximum(other, 0)], origin)
    return Restraints(site, other, kind, origin, jnp.asarray(normal),
                      *(jnp.asarray(np.array(c, float)) for c in cols[5:10]), np.array(cols[10], bool))


def _softplus(x):
    return jnp.logaddexp(x, 0.0)


def site_forces(r: Restraints, pos, vel, pretension_on=0.0, pretension_force=0.0, *, eps: float = 2e-3,
                v_slip: float = 0.02):
    """Forces (r, 3) [N] on the rows' sites from their positions/velocities (nsite, 3) in the world.

    ``pretension_on``: 0…1, how far the pre-tensioner has fired (it takes the slack out and adds
    ``pretension_force`` [N], shared equally by the belt rows, so that the belt tension it adds in
    all is ``pretension_force``). Returns (forces, belt tension (r,) [N], 0 for non-belt rows); a
    tether's reaction on its other site is −force.
    """
    p, v = pos[r.site], vel[r.site]
    n = r.normal
    # planes: penetration d = (origin − p)·n ≥ 0 pushes along n
    d = jnp.sum((r.origin - p) * n, axis=-1)
    on = jax.nn.sigmoid(d / eps)
    vn = jnp.sum(v * n, axis=-1)
    normal_force = r.k * eps * _softplus(d / eps) + r.c * jnp.maximum(-vn, 0.0) * on
    vt = v - vn[:, None] * n
    speed = jnp.sqrt(jnp.sum(vt * vt, axis=-1) + 1e-12)
    friction = -(r.mu * normal_force * jnp.tanh(speed / v_slip) / speed)[:, None] * vt
    rel = p - r.origin
    shear = -(r.kt * on)[:, None] * (rel - jnp.sum(rel * n, axis=-1)[:, None] * n)
    f_plane = normal_force[:, None] * n + friction + shear
    # belts: stretch s = (p − origin)·n − slack ≥ 0 pulls back along −n
    s = jnp.sum((p - r.origin) * n, axis=-1) - r.slack * (1.0 - pretension_on)
    tension = r.k * eps * _softplus(s / eps) + r.c * jnp.maximum(vn, 0.0) * jax.nn.sigmoid(s / eps)
    tension = tension + pretension_force * pretension_on / max(int(np.sum(r.belt)), 1)
    f_belt = -tension[:, None] * n
    # tethers: spring–damper to the anchor (vehicle) or to another site
    anchor = jnp.where((r.other >= 0)[:, None], pos[jnp.maximum(r.other, 0)] + r.origin, r.origin)
    v_anchor = jnp.where((r.other >= 0)[:, None], vel[jnp.maximum(r.other, 0)], 0.0)
    f_tether = -r.k[:, None] * (p - anchor) - r.c[:, None] * (v - v_anchor)
    kind = r.kind[:, None]
    f = jnp.where(kind == 0, f_plane, jnp.where(kind == 1, f_belt, f_tether))
    return f, jnp.where(r.belt, tension, 0.0)


def forces_to_xfrc(r: Restraints, site_body: np.ndarray, nbody: int, pos, xipos, f):
    """(nbody, 6) ``xfrc_applied``: each row's force at its site (and a tether's reaction at its
    other site) as a force and a moment about the body's centre of mass."""
    bodies = site_body[r.site]
    p = pos[r.site]
    out = jnp.zeros((nbody, 6), f.dtype)
    out = out.at[bodies, :3].add(f)
    out = out.at[bodies, 3:].add(jnp.cross(p - xipos[bodies], f))
    tether = r.other >= 0
    if np.any(tether):
        idx = np.flatnonzero(tether)
        ob = site_body[r.other[idx]]
        po = pos[r.other[idx]]
        out = out.at[ob, :3].add(-f[idx])
        out = out.at[ob, 3:].add(jnp.cross(po - xipos[ob], -f[idx]))
    return out
