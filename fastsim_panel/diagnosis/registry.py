"""The effects a diagnosis tries: the built-in ones, plus any registered.

Every list of effects the search, the reports, the dashboard and the evaluation need is read from
here: the candidates (:func:`registered`), their names, the run conditions of
"no effect" (:func:`neutral_conditions`) and the effects a context excludes (:func:`excluded_in`).

Adding an effect: write its module (:class:`fastsim_panel.diagnosis.effects.base.Effect`) and
``register(MyEffect())``; for a built-in one, add it to
:data:`fastsim_panel.diagnosis.effects.BUILTIN`.
"""

from __future__ import annotations

import contextlib

from fastsim_panel.diagnosis.effects import BUILTIN, Effect

_EFFECTS: dict[str, Effect] = {}


def register(effect: Effect, *, replace: bool = False) -> Effect:
    """Add an effect to every diagnosis from now on (after those registered before it).

    Parameters
    ----------
    effect : Effect
        An instance (its ``name`` must be new, unless ``replace``).
    replace : bool, optional
        Replace the effect registered under the same name, in its place.

    Returns
    -------
    Effect
        ``effect``.

    Raises
    ------
    ValueError
        No name, or a name already registered (without ``replace``).
    """
    if not effect.name:
        raise ValueError(f"an effect needs a name: {type(effect).__name__}")
    if effect.name in _EFFECTS and not replace:
        raise ValueError(f"effect {effect.name!r} is registered already")
    _EFFECTS[effect.name] = effect
    return effect


def unregister(name: str) -> None:
    """Remove a registered effect (no error when it is not registered).

    Parameters
    ----------
    name : str
        The effect's name.
    """
    _EFFECTS.pop(name, None)


@contextlib.contextmanager
def registered_while(effect: Effect):
    """Register ``effect`` for the duration of a ``with`` block (tests, experiments).

    Parameters
    ----------
    effect : Effect
        The effect (its name must be new).

    Yields
    ------
    Effect
        ``effect``.
    """
    register(effect)
    try:
        yield effect
    finally:
        unregister(effect.name)


def registered() -> tuple[Effect, ...]:
    """Every registered effect, in the order the search tries them."""
    return tuple(_EFFECTS.values())


def names() -> tuple[str, ...]:
    """Names of the registered effects, in order."""
    return tuple(_EFFECTS)


def get(name: str) -> Effect:
    """The registered effect of this name (``KeyError`` when none).

    Parameters
    ----------
    name : str
        The effect's name.

    Returns
    -------
    Effect
    """
    return _EFFECTS[name]


def excluded_in(kind: str) -> list[str]:
    """Names of the registered effects that cannot occur in a context (``"road"`` or ``"dyno"``).

    Parameters
    ----------
    kind : str
        ``"road"`` or ``"dyno"``.

    Returns
    -------
    list of str
    """
    return [e.name for e in _EFFECTS.values() if kind not in e.contexts]


def neutral_conditions() -> dict:
    """Run conditions of "no effect" that are the engine's own defaults, of every registered effect."""
    out: dict = {}
    for e in _EFFECTS.values():
        out.update(e.neutral_conditions())
    return out


for _effect in BUILTIN:
    register(_effect)
