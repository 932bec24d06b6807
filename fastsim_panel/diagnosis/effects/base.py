"""What an effect is: the protocol every module of :mod:`fastsim_panel.diagnosis.effects` implements.

An effect declares, in its own module and nowhere else:

* ``name`` (the output vocabulary) and ``label`` (human words);
* ``signature``: the physical signature it is tested for in the residual, and
  :meth:`Effect.regressor`: the per-second quantity its power scales with (the dashboard's
  evidence plot);
* ``contexts``: where it can occur (``"road"``, ``"dyno"``: a dynamometer has no grade, wind,
  outside air or cabin climate to miss);
* :meth:`Effect.neutral_conditions`: the run conditions of "no effect" that are the engine's own
  defaults (a simulation with them is the current model's, simulated once), and, for a scalar
  effect, ``null`` and ``physical`` (its physical range);
* :meth:`Effect.fit` (and the hook :meth:`Effect.after_fit`), ``separate_evidence`` (keys of
  ``EffectFit.detail`` holding held-out gains on data of its own, added to the shape score) and
  :meth:`Effect.plausible` (its signature checks);
* :meth:`Effect.explain`: the plain-words finding, with units (:meth:`Effect.finding_text` adds
  its energy over the trip in kWh, :meth:`Effect.energy_kwh`);
* :meth:`Effect.truth`: when an evaluation trip must or may name it (:mod:`fastsim_panel.evaluation`).

:func:`fastsim_panel.diagnosis.registry.register` adds an effect to the search, the reports,
the dashboard and the evaluation.
"""

from __future__ import annotations

import inspect

import numpy as np

from fastsim_panel.diagnosis.context import EffectFit, FitContext
from fastsim_panel.diagnosis.evidence import band_signature, edge_or_range
from fastsim_panel.diagnosis.fitting import fit_scalar
from fastsim_panel.units import S_PER_H

#: an effect's ``contexts``: every recording
ROAD_AND_DYNO = ("road", "dyno")
#: an effect's ``contexts``: road recordings only
ROAD_ONLY = ("road",)


def fmt_kw(x: float) -> str:
    """A power with its sign and unit, ``n/a`` when not finite.

    Parameters
    ----------
    x : float
        Power [kW].

    Returns
    -------
    str
        E.g. ``"+1.25 kW"``.
    """
    return "n/a" if not np.isfinite(x) else f"{x:+.2f} kW"


def corr(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two series [-] (0 when either is constant).

    Parameters
    ----------
    a, b : ndarray
        Two series of the same length (any unit).

    Returns
    -------
    float
        The correlation [-].
    """
    a = a - a.mean()
    b = b - b.mean()
    d = np.sqrt(np.dot(a, a) * np.dot(b, b))
    return float(np.dot(a, b) / d) if d > 0 else 0.0


class Effect:
    """Base class: one named missing effect (see the module notes for what it declares).

    ``evidence_is_heldout_sse``: the effect's evidence is its held-out squared error alone, so
    the search may leave a hopeless fit unrefined (:attr:`FitContext.coarse_above_sse`).
    """

    name: str = ""
    label: str = ""
    signature: str = ""
    contexts: tuple[str, ...] = ROAD_AND_DYNO
    evidence_is_heldout_sse: bool = True
    #: keys of ``EffectFit.detail`` holding held-out log-likelihood gains on separate data [-]
    separate_evidence: tuple[str, ...] = ()
    #: key of ``EffectFit.detail`` holding the held-out log-likelihood gain the effect is judged on
    #: in place of its gain over the current model (the cold start: its gain over the current model
    #: with a free constant scale, :func:`.evidence.heldout_evidence`); empty: the gain over the model
    evidence_key: str = ""
    #: descriptive parameters left out of the candidate table (they are no fitted number)
    descriptive_parameters: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs):
        # an override without its own parameter documentation takes the protocol's (its own first
        # paragraph kept): the protocol is documented once, here
        super().__init_subclass__(**kwargs)
        for name, member in list(vars(cls).items()):
            if not callable(member) or name.startswith("_"):
                continue
            base_doc = next((inspect.getdoc(getattr(b, name)) for b in cls.__mro__[1:]
                             if getattr(getattr(b, name, None), "__doc__", None)), None)
            own = inspect.cleandoc(member.__doc__) if member.__doc__ else ""
            if base_doc and not own:
                member.__doc__ = base_doc
            elif base_doc and "Parameters\n" not in own and "Parameters\n" in base_doc:
                head = own or base_doc.split("\n\n")[0]
                member.__doc__ = head + "\n\n" + base_doc[base_doc.index("Parameters\n"):]

    def applicable(self, ctx: FitContext) -> bool:
        """Whether the effect can be fitted to this recording (e.g. an engine for a cold start).

        Parameters
        ----------
        ctx : FitContext
            The recording.

        Returns
        -------
        bool
        """
        return True

    def prepare(self, ctx: FitContext) -> None:
        """Once per recording, before any fit: set what the fits share (default: nothing).

        Parameters
        ----------
        ctx : FitContext
            The recording; an effect may set its fields (the cold start sets ``thermal_available``).
        """

    def neutral_conditions(self) -> dict:
        """Run conditions of "no effect" that equal the engine's defaults (given or left out, the same run).

        Returns
        -------
        dict
            ``{condition: value}``; empty by default.
        """
        return {}

    def fit(self, ctx: FitContext, current: dict, current_pred: np.ndarray) -> EffectFit:
        """Fit the effect on top of the current model.

        Parameters
        ----------
        ctx : FitContext
            The recording, its folds and the simulation helpers.
        current : dict
            Run conditions of the current model (the effects accepted so far).
        current_pred : ndarray
            The channel simulated with ``current`` [kW].

        Returns
        -------
        EffectFit
            Parameters, run conditions, re-simulated channel and held-out scores.
        """
        raise NotImplementedError

    def after_fit(self, fit: EffectFit, ctx: FitContext, current: dict, current_pred: np.ndarray) -> EffectFit:
        """A second stage of the fit run by the search after :meth:`fit` (default: none).

        Parameters
        ----------
        fit : EffectFit
            The result of :meth:`fit`.
        ctx : FitContext
            The recording (its ``settings`` say which stages are on).
        current : dict
            Run conditions of the current model.
        current_pred : ndarray
            Its simulated channel [kW].

        Returns
        -------
        EffectFit
        """
        return fit

    def plausible(self, fit: EffectFit, ctx: FitContext | None = None,
                  residual_kw: np.ndarray | None = None) -> tuple[bool, str]:
        """Whether the fitted effect shows its physical signature (and why not).

        The base class accepts every fit.

        Parameters
        ----------
        fit : EffectFit
            The effect fitted on top of the current model.
        ctx : FitContext, optional
            The recording; without it (or ``residual_kw``) only the parameter checks apply.
        residual_kw : ndarray, optional
            Residual measured - simulated of the current model with the other accepted effects
            refitted [kW], which this effect is to explain.

        Returns
        -------
        ok : bool
            The fit shows the signature.
        why : str
            What was checked (or why it failed), for the candidate table.
        """
        return True, ""

    def explain(self, fit: EffectFit, ctx: FitContext, residual_kw: np.ndarray) -> str:
        """The finding in plain words: what was left out (with units) and the evidence in the residual.

        Parameters
        ----------
        fit : EffectFit
            The accepted fit.
        ctx : FitContext
            The recording.
        residual_kw : ndarray
            Residual of the current model with the other findings refitted [kW].

        Returns
        -------
        str
        """
        raise NotImplementedError

    #: value of "no effect" of a fitted parameter (parameter -> value): a finding's 95 % interval
    #: must exclude it (:func:`fastsim_panel.diagnosis.explain.null_in_interval`)
    nulls: dict = {}

    def null_of(self, parameter: str) -> float | None:
        """The value of ``parameter`` that means "no effect".

        Parameters
        ----------
        parameter : str
            A fitted parameter's name.

        Returns
        -------
        float or None
            Its null value, in the parameter's unit (``None``: the parameter has none).
        """
        return self.nulls.get(parameter)

    def energy_kwh(self, fit: EffectFit, ctx: FitContext) -> float:
        """Energy the fitted effect adds to the channel over the compared seconds (NaN if unknown).

        From ``fit.detail["delta_kw"]``, the re-simulated change of the channel [kW], at 1 Hz.

        Parameters
        ----------
        fit : EffectFit
            The fit.
        ctx : FitContext
            The recording (its valid seconds).

        Returns
        -------
        float
            The energy [kWh].
        """
        delta = fit.detail.get("delta_kw")
        if delta is None:
            return float("nan")
        return float(np.sum(np.asarray(delta, float)[ctx.valid])) / S_PER_H

    def finding_text(self, fit: EffectFit, ctx: FitContext, residual_kw: np.ndarray) -> str:
        """:meth:`explain`, then the effect's energy over the trip [kWh].

        Parameters
        ----------
        fit : EffectFit
            The accepted fit.
        ctx : FitContext
            The recording.
        residual_kw : ndarray
            Residual of the current model with the other findings refitted [kW].

        Returns
        -------
        str
        """
        return f"{self.explain(fit, ctx, residual_kw)} Energy: {self.energy_kwh(fit, ctx):+.2f} kWh over the trip."

    @staticmethod
    def reported_parameters(parameters: dict) -> dict:
        """The parameters shown in tables: the scalars and texts (a per-second series left out).

        Parameters
        ----------
        parameters : dict
            A fit's parameters.

        Returns
        -------
        dict
        """
        return {k: v for k, v in parameters.items() if not isinstance(v, (list, np.ndarray))}

    def regressor(self, time_s: np.ndarray, speed_mps: np.ndarray, parameters: dict,
                  mass_kg: float) -> tuple[np.ndarray, np.ndarray, str]:
        """The quantity the effect's missing power scales with, per second (the evidence plot's x).

        Parameters
        ----------
        time_s, speed_mps : ndarray
            Time [s] and speed [m/s] of the recording.
        parameters : dict
            The finding's fitted parameters.
        mass_kg : float
            Vehicle test mass [kg].

        Returns
        -------
        x : ndarray
            The regressor (unit in ``label``); default: time along the trip [s].
        mask : ndarray of bool
            Seconds where it is shown.
        label : str
            Axis label with unit.
        """
        return np.asarray(time_s, float), np.ones(len(time_s), bool), "time [s]"

    def truth(self, trip) -> str | None:
        """Whether an evaluation trip ``must`` or ``may`` name the effect, or it is ``neutral`` there.

        Parameters
        ----------
        trip : fastsim_panel.evaluation.TripChannels
            What was taken out of the trip's recording (heater power, elevation, payload, ambient).

        Returns
        -------
        str or None
            ``"must"``, ``"may"``, ``"neutral"`` (neither credited nor false), or ``None`` (a false
            finding if named).
        """
        return None


class ScalarEffect(Effect):
    """An effect with one scalar parameter mapped to one run condition.

    ``grid`` is the search range (its end points are the bounds: a fit stopped there is
    rejected), ``null`` the value of "no effect", ``physical`` the range of values the effect can
    physically take, ``unit`` the parameter's unit.  ``null_is_engine_default``: the run
    condition at ``null`` is the engine's own default (:meth:`neutral_conditions`).
    """

    param: str = ""
    unit: str = ""
    grid: tuple[float, ...] = ()
    null: float = 0.0
    physical: tuple[float, float] | None = None
    null_is_engine_default: bool = True

    def neutral_conditions(self) -> dict:
        return {self.param: self.null} if self.null_is_engine_default else {}

    def null_of(self, parameter: str) -> float | None:
        """The value of ``parameter`` that means "no effect": ``null`` for the effect's scalar.

        Parameters
        ----------
        parameter : str
            A fitted parameter's name.

        Returns
        -------
        float or None
            Its null value, in the parameter's unit (``None``: the parameter has none).
        """
        return float(self.null) if parameter == self.param else super().null_of(parameter)

    def plausible(self, fit, ctx=None, residual_kw=None):
        ok, why = edge_or_range(fit, self.param, self.physical)
        if not ok or ctx is None or residual_kw is None:
            return ok, why
        return band_signature(ctx, fit.detail["delta_kw"], residual_kw)

    def conditions_for(self, value: float) -> dict:
        """The run conditions of the effect at a parameter value.

        Parameters
        ----------
        value : float
            The parameter, in its unit.

        Returns
        -------
        dict
        """
        return {self.param: float(value)}

    def fit(self, ctx, current, current_pred):
        sf = fit_scalar(ctx, self.name, list(self.grid), self.conditions_for, current, null=self.null)
        return EffectFit(self.name, {self.param: round(sf.best, 4)}, self.conditions_for(sf.best), sf.predicted_kw,
                         sf.cv_sse, sf.fold_sse, {"delta_kw": sf.predicted_kw - current_pred},
                         heldout_sq=sf.heldout_sq, fold_params=sf.fold_params, at_edge=sf.at_edge)
