"""The sensing-model seam of the engine: the models, one file each, listed in :data:`MODELS`.

A model's file holds its ``Field`` (a NamedTuple: the sensors and one run's parameters, which the
loop carries through every step) and compiled functions of it. The estimators ask, through the
questions below, which call the model whose ``Field`` they are given (chosen when numba compiles,
not at run time):

- ``mean(f, j, d2)``: sensor j's mean reading at squared horizontal distance d2;
- ``slope(f, j, d2)``: c in d mean / d(x, y) = c (x - x_j, y - y_j);
- ``slope_derivative(f, j, d2)``: dc / d d2 (the mean's Hessian is c I + 2 dc/dd2 d d');
- ``probability(f, j, d2)``: P_d, the probability that it is heard;
- ``log_heard_state(f, j, d2, heard)``: the log-likelihood of its heard state beside its reading's;
- ``edge(f, j, heard) -> (edge, width, miss)``: that likelihood as the Gaussian filters condition on
  it, (1 - miss) Phi((edge - d) / width) (width 0: a step); edge 0: nothing to condition on;
- ``hard_edge(f) -> (hard, range2, miss)``: whether P_d is 1 - miss within range2 and 0 beyond (the
  particle filter's shortcut);
- ``reading_noise(f, kind, mean, scale, count) -> (bias, variance)``: what the estimators take for a
  reading's noise, given the scenario's measurement noise and the number heard;
- ``bound_probability(f, j, d2)``: P_d as the bound's expected information weighs it (the radio's
  Phi from a table, within 2e-10);
- ``threshold(f) -> (level, loss)``: for a model whose packet is heard when its reading clears a level
  (and is not lost), that level and the loss (NaN: not such a model); what the bias states condition on.

:func:`information` sums the readings' expected Fisher information from these, for replay.

The loop calls the model itself (a constant of the compiled loop, :func:`rfnoc.engine.kernel.loops`):

- ``params(model)`` (Python): its run-independent parameters; ``draws(model)`` (Python): whether a run
  draws from its detection and its radio streams; ``example()`` (Python): a one-sensor core
  ``Sensing`` of the model (what ``engine.warm_up`` compiles on);
- ``field(sx, sy, range_, peak, params)``: the run's ``Field``;
- ``start(f, st, tx, ty)``: what it carries from sample to sample (drawing from the radio stream);
- ``observe(f, state, tx, ty, streams, z_noise, z, heard, heard_ids, work) -> (count, bias,
  variance, info)``: hear at the truth and fill the readings, the heard flags and ids; ``info``: the
  readings' expected Fisher information at the truth times their variance (``fisher``).

Adding a model: its file, its name in ``rfnoc.engine.SENSING_MODELS``, the literal of ``sensing.model`` in
:mod:`rfnoc.scenario` (and its conversion to the core model), and its tests.
"""

from __future__ import annotations

import importlib
from typing import Any

from numba.extending import overload

from . import SENSING_MODELS
from .fisher import information_terms
from .jit import step

# sensing.model -> its compiled model
MODELS = {name: importlib.import_module(f"{__package__}.{name}") for name in SENSING_MODELS}
_BY_FIELD = {m.Field: m for m in MODELS.values()}
Field = Any  # any model's (for annotations)
_OPTIONS: Any = {"cache": True, "error_model": "numpy", "_nrt": False}


def _model(f: Any) -> Any:
    return _BY_FIELD[f.instance_class]


def mean(f, j, d2):
    raise NotImplementedError("compiled only")  # the questions are answered inside compiled code


def slope(f, j, d2):
    raise NotImplementedError("compiled only")


def slope_derivative(f, j, d2):
    raise NotImplementedError("compiled only")


def probability(f, j, d2):
    raise NotImplementedError("compiled only")


def log_heard_state(f, j, d2, heard):
    raise NotImplementedError("compiled only")


def edge(f, j, heard):
    raise NotImplementedError("compiled only")


def hard_edge(f):
    raise NotImplementedError("compiled only")


def reading_noise(f, kind, mean, scale, count):
    raise NotImplementedError("compiled only")


def bound_probability(f, j, d2):
    raise NotImplementedError("compiled only")


def threshold(f):
    raise NotImplementedError("compiled only")


@overload(mean, jit_options=_OPTIONS)
def _mean(f, j, d2):
    impl = _model(f).mean
    return lambda f, j, d2: impl(f, j, d2)


@overload(slope, jit_options=_OPTIONS)
def _slope(f, j, d2):
    impl = _model(f).slope
    return lambda f, j, d2: impl(f, j, d2)


@overload(slope_derivative, jit_options=_OPTIONS)
def _slope_derivative(f, j, d2):
    impl = _model(f).slope_derivative
    return lambda f, j, d2: impl(f, j, d2)


@overload(probability, jit_options=_OPTIONS)
def _probability(f, j, d2):
    impl = _model(f).probability
    return lambda f, j, d2: impl(f, j, d2)


@overload(log_heard_state, jit_options=_OPTIONS)
def _log_heard_state(f, j, d2, heard):
    impl = _model(f).log_heard_state
    return lambda f, j, d2, heard: impl(f, j, d2, heard)


@overload(edge, jit_options=_OPTIONS)
def _edge(f, j, heard):
    impl = _model(f).edge
    return lambda f, j, heard: impl(f, j, heard)


@overload(hard_edge, jit_options=_OPTIONS)
def _hard_edge(f):
    impl = _model(f).hard_edge
    return lambda f: impl(f)


@overload(reading_noise, jit_options=_OPTIONS)
def _reading_noise(f, kind, mean, scale, count):
    impl = _model(f).reading_noise
    return lambda f, kind, mean, scale, count: impl(f, kind, mean, scale, count)


@overload(bound_probability, jit_options=_OPTIONS)
def _bound_probability(f, j, d2):
    impl = _model(f).bound_probability
    return lambda f, j, d2: impl(f, j, d2)


@overload(threshold, jit_options=_OPTIONS)
def _threshold(f):
    impl = _model(f).threshold
    return lambda f: impl(f)


@step
def information(f, tx, ty):
    """The readings' expected Fisher information at the truth (tx, ty), times their variance (xx, xy,
    yy), summed over the sensors with the bound's P_d: what replay scores against (nothing drawn)."""
    j00 = j01 = j11 = 0.0
    for j in range(f.sx.shape[0]):
        dx, dy = tx - f.sx[j], ty - f.sy[j]
        d2 = dx * dx + dy * dy
        a, c, e = information_terms(slope(f, j, d2), bound_probability(f, j, d2), dx, dy)
        j00, j01, j11 = j00 + a, j01 + c, j11 + e
    return j00, j01, j11
