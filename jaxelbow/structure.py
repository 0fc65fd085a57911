"""How fitted quantities become per-condition parameters of a model (:mod:`jaxelbow.model`).

A :class:`Structure` is a tuple of :class:`Quantity` (name, bounds, published value, unit, which
conditions it acts on) and a pure function from their values to the model's parameter pytree
stacked over conditions. :func:`free_structure` works for any model: every condition its own
value of each fit parameter. A model adds its own hypotheses as named structures
(``model.structures``; the elbow's ``paper`` structure is in :mod:`jaxelbow.models.elbow.structure`).

Quantities not freed are held at their published values.
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import jax.numpy as jnp

from .errors import InputError

__all__ = ["Quantity", "Structure", "free_structure", "make_structure", "check_free"]


@dataclass(frozen=True)
class Quantity:
    name: str
    bounds: tuple[float, float]
    paper: float
    unit: str
    conditions: tuple[str, ...]  # the conditions whose parameters it enters
    description: str = ""
    published: bool = True  # False: not in the source study; ``paper`` is then only the start value
    #: the model parameter whose value it is (e.g. "latency"), or None for a quantity that scales or
    #: sets several (the elbow's relaxed gain factor, its tensed damping); what the fit asks the model about
    #: (``model.latency_params``, ``model.time_constant_params``)
    param: str | None = None


@dataclass(frozen=True)
class Structure:
    name: str
    conditions: tuple[str, ...]
    quantities: tuple[Quantity, ...]
    free: tuple[str, ...]
    build: Callable[[Mapping[str, object]], Mapping[str, object]] = field(compare=False, repr=False)
    model: object = field(default=None, compare=False, repr=False)  # the model whose Params ``build`` makes

    @property
    def free_quantities(self) -> tuple[Quantity, ...]:
        return tuple(q for q in self.quantities if q.name in self.free)

    def values(self, free_values: Mapping[str, object]) -> dict[str, object]:
        """All quantity values: the free ones given, the rest at their paper values."""
        out = {q.name: q.paper for q in self.quantities}
        out.update(free_values)
        return out

    def params(self, free_values: Mapping[str, object]):
        """The model's Params with a trailing condition axis (leaves: batch + (n_conditions,))."""
        per = self.build(self.values(free_values))
        leaves = []
        Params = self.model.Params
        for name in Params._fields:
            cols = [jnp.asarray(getattr(per[c], name)) for c in self.conditions]
            shape = jnp.broadcast_shapes(*(x.shape for x in cols))
            leaves.append(jnp.stack([jnp.broadcast_to(x, shape) for x in cols], axis=-1))
        return Params(*leaves)

    def condition_params(self, free_values: Mapping[str, object]) -> dict[str, object]:
        return dict(self.build(self.values(free_values)))


def _check_conditions(model, conditions) -> tuple[str, ...]:
    conditions = tuple(conditions)
    for c in conditions:
        if c not in model.conditions:
            raise InputError(f"unknown condition {c!r}; valid: {', '.join(model.conditions)}")
    return conditions


def free_structure(model, conditions: Sequence[str] | None = None, free: Sequence[str] | None = None) -> Structure:
    """Every condition its own value of each of ``model.fit_params``; ``free`` lists parameter
    names (e.g. ("kp", "latency")); the default frees all of the model's ``default_free``."""
    conditions = _check_conditions(model, model.conditions if conditions is None else conditions)
    if free is None:
        free = model.default_free
    check_free(free, model.fit_params, "free")
    quantities = tuple(
        Quantity(f"{p}[{c}]", model.bounds[p], float(getattr(model.preset(c), p)), model.param_units[p], (c,), f"{p}, {c}",
                 published=model.presets_published, param=p)
        for c in conditions
        for p in model.fit_params
    )
    free_names = tuple(f"{p}[{c}]" for c in conditions for p in free)

    def build(v):
        return {c: model.preset(c)._replace(**{p: v[f"{p}[{c}]"] for p in model.fit_params}) for c in conditions}

    return Structure("free", conditions, quantities, free_names, build, model)


def named_free(name: str, fields: Sequence[str]) -> Callable:
    """A structure builder for a model's ``structures``: the free structure that frees ``fields``
    (one value per condition), called ``name`` (e.g. the body's "gains" or "gains+latencies")."""
    fields = tuple(fields)

    def build(model, conditions=None, free=None) -> Structure:
        if free is not None and tuple(free) != fields:
            raise InputError(f"the {name!r} structure frees {', '.join(fields)}; it takes no other --free")
        return dataclasses.replace(free_structure(model, conditions, fields), name=name)

    build.__doc__ = f"The {name!r} structure: free {', '.join(fields)} per condition."
    return build


def check_free(free, names, structure):
    unknown = [f for f in free if f not in names]
    if unknown:
        raise InputError(f"--free {unknown[0]!r} is not a quantity of the {structure!r} structure; valid: {', '.join(names)}")
    if not free:
        raise InputError("nothing to fit: the list of free quantities is empty")


def make_structure(model, name: str, conditions: Sequence[str] | None = None, free: Sequence[str] | None = None) -> Structure:
    """The structure ``name`` of ``model`` ("free" always exists)."""
    builders = {**model.structures, "free": free_structure}
    if name not in builders:
        raise InputError(f"unknown structure {name!r}; valid: {', '.join(builders)}")
    conditions = _check_conditions(model, model.conditions if conditions is None else conditions)
    return builders[name](model, conditions, free)
