"""The controller interface: what every control law implements, and what the engines read of it.

A law is a subclass of :class:`ControlLaw` registered by name (:mod:`.registry`: the built-in
laws, and third-party ones under the entry point group ``heli_afsmc.controllers``). It has

* its parameter section: :attr:`ControlLaw.SPECS`, ParamSpecs named ``<name>.<parameter>`` in
  the controller's section of the one parameter file (validated with the rest; a node declares
  each with its descriptor), and :meth:`ControlLaw.parse`, which turns the validated values into
  the object the law reads (``config.sections[name]``);
* its compiled step, one numba function of the signature :data:`STEP_SIGNATURE`::

      step(meas, ref, loops, params, state, outputs) -> None

  ``meas`` (12,) is the measured state and ``ref`` (10,) the reference, the layouts of
  :mod:`heli_common.signals`; ``loops`` the bits of the loops due (:data:`CONTROL`,
  :data:`APPROX`, :data:`ADAPT`; :data:`RESTART` on the first tick); ``params`` and ``state``
  the law's own flat float arrays (gains, and what it carries from tick to tick), laid out by the
  law's module alone; ``outputs`` (>= :data:`HEAD_SIZE`,) receives ``U`` and the diagnostics
  every engine records (:data:`OUT_U`, :data:`OUT_S`, :data:`OUT_F_HAT`: a law without a
  sliding surface or an approximation leaves them 0; :data:`OUT_FORCE`, written by the shared inversion), then the law's own
  (:attr:`ControlLaw.DIAGNOSTICS`, e.g. integrator states);
* its state and reset (:meth:`ControlLaw.reset`), run-time retuning (:meth:`ControlLaw.retune`);
* which loops it runs (:attr:`ControlLaw.LOOPS`), at the rates of :class:`heli_common.rates.Rates`.

Around every law sits the actuator compensation (:mod:`.predictor`, off unless
``compensation.*`` is set): the step reads the state and the reference predicted over the
actuators' delay, each ``U`` it gives joins the commands in flight, and the torques the
flapping's rate damping takes away are added to it.

Every engine calls the same compiled step: the node in Python through
:meth:`ControlLaw.step_vector`, the offline engine's compiled tick loop through a function
pointer of that one signature (:meth:`ControlLaw.compiled`), so graph == offline holds for any law.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import types
from numba.core.types.function_type import CompileResultWAP

from heli_common.params import NOMINAL, HeliParams
from heli_common.paramspec import ParamSpec
from heli_common.signals import REFERENCE_SIZE, STATE_SIZE, Reference, VehicleState
from heli_controller_node import predictor

# Bits of ``loops``.
ADAPT, APPROX, CONTROL, RESTART = 1, 2, 4, 8
LOOP_NAMES = ("control", "approximation", "adaptation")

# The head of ``outputs``, the same for every law.
OUT_U = slice(0, 4)
"""Virtual control ``U = [Tm N, Q1, Q2, Q3 N m]``."""
OUT_S = slice(4, 10)
"""Sliding variables of the channels ``[x, y, z, phi, theta, psi]`` (0 for a law without them)."""
OUT_F_HAT = slice(10, 16)
"""The learned approximation ``f_hat`` per channel (0 for a law without one)."""
OUT_FORCE = slice(16, 19)
"""The demanded world-frame force ``m (a + g e3)`` of the position loop, N, before the tilt limiter
(its z after the floor at 0.1 m g): what the saturation metrics read. The shared inversion
(:func:`heli_controller_node.inversion.thrust_and_attitude`) writes it for every law that ends in it."""
HEAD_SIZE = 19

_ARRAY = types.float64[::1]
STEP_SIGNATURE = types.void(_ARRAY, _ARRAY, types.int64, _ARRAY, _ARRAY, _ARRAY)
"""``step(meas, ref, loops, params, state, outputs)``: every law's compiled step has this type."""


class LawError(ValueError):
    """A law refused: its message is one line naming the law (and the tick)."""


@dataclass(frozen=True)
class Loops:
    """Which loops run at a tick."""

    control: bool = True
    approximation: bool = True
    adaptation: bool = True


ALL_LOOPS = Loops()


def loop_bits(loops: Loops) -> int:
    """``loops`` as the step's bit mask."""
    return (CONTROL if loops.control else 0) | (APPROX if loops.approximation else 0) | (ADAPT if loops.adaptation else 0)


@dataclass
class ControlOutput:
    """Virtual control ``U`` (4,) and what the law records with it: ``s``, ``f_hat`` (6,), the demanded
    force (3,, world frame, N, before the tilt limiter) and its own diagnostics by name."""

    u: np.ndarray
    s: np.ndarray
    f_hat: np.ndarray
    demanded_force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    diagnostics: Mapping[str, np.ndarray] = field(default_factory=dict)


class ControlLaw:
    """Base of every control law (module doc). A subclass sets the class attributes and
    :meth:`setup`; the rest (buffers, checks, the Python and compiled paths) is here.

    Parameters
    ----------
    config : heli_controller_node.config.ControllerConfig
        Shared gains, rates and every law's section.
    params : HeliParams
        The model the law believes in (always the nominal Table 2).
    """

    name: ClassVar[str] = ""
    SPECS: ClassVar[tuple[ParamSpec, ...]] = ()
    LOOPS: ClassVar[tuple[str, ...]] = ("control",)
    DIAGNOSTICS: ClassVar[Mapping[str, slice]] = {}
    kernel: ClassVar[Any] = None  # the compiled step (a numba dispatcher)

    @classmethod
    def parse(cls, values: Mapping[str, Any]) -> Any:
        """This law's section from the validated flat values (default: the values under ``<name>.``)."""
        prefix = cls.name + "."
        return {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}

    def __init__(self, config, params: HeliParams = NOMINAL) -> None:
        self.params = params
        self.config = config
        self.dt = 1.0 / config.rates.control_hz
        self.law_params, self.law_state, self.outputs = self.setup(config)
        self._check_arrays()
        self._meas = np.empty(STATE_SIZE)
        self._ref = np.empty(REFERENCE_SIZE)
        self.predictor_params = predictor.pack_predictor(config.compensation_delay_s, config.rates.control_hz, params,
                                                          config.compensation_flapping_tau_s)
        self.predictor_state = predictor.predictor_state(self.predictor_params, params)
        self._predicted_meas = np.empty(STATE_SIZE)
        self._predicted_ref = np.empty(REFERENCE_SIZE)
        self._restart = True
        self._compiled = None
        self._load_kernel()

    # -- what a law provides ----------------------------------------------------------------

    def setup(self, config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The law's ``(params, state, outputs)`` arrays for ``config``, its state at rest."""
        raise NotImplementedError

    def retune(self, config) -> None:
        """Take new gains (same rates), keeping the state (default: a fresh ``params`` array copied in place)."""
        params, _, _ = self.setup(config)
        if params.shape != self.law_params.shape:
            raise LawError(f"controller {self.name}: retuning changed the parameter layout")
        self.law_params[:] = params
        self.config = config

    def needs_fresh(self, config) -> bool:
        """Whether ``config`` changes something only a new law object takes (default: nothing)."""
        return False

    def reset(self) -> None:
        """Back to the state at rest (what was learned or integrated is forgotten); the next tick restarts."""
        _, state, _ = self.setup(self.config)
        self.law_state[:] = state
        self.outputs[:] = 0.0
        self.predictor_state[:] = predictor.predictor_state(self.predictor_params, self.params)
        self._restart = True

    # -- what every law has -------------------------------------------------------------------

    def _check_arrays(self) -> None:
        for what, a, size in (("params", self.law_params, 0), ("state", self.law_state, 0), ("outputs", self.outputs, HEAD_SIZE)):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous and a.size >= size):
                shape = getattr(a, "shape", type(a).__name__)
                raise LawError(f"controller {self.name}: {what} must be a contiguous float64 vector of >= {size} values, "
                               f"got {shape} (before tick 0)")

    def _load_kernel(self) -> None:
        """Load the compiled step (numba's disk cache, once per process) now, on scratch copies,
        so that the first real tick is not late (in a paced flight a late first command would
        trip the plant's failsafe)."""
        type(self).kernel(np.zeros(STATE_SIZE), np.zeros(REFERENCE_SIZE), RESTART | ADAPT | APPROX | CONTROL,
                          self.law_params.copy(), self.law_state.copy(), self.outputs.copy())

    def compiled(self) -> CompileResultWAP:
        """The step as a first-class function of :data:`STEP_SIGNATURE`, for a compiled caller (the offline loop)."""
        if self._compiled is None:
            kernel = type(self).kernel
            try:
                kernel.compile(STEP_SIGNATURE.args)
                self._compiled = CompileResultWAP(kernel.overloads[STEP_SIGNATURE.args])
            except Exception as exc:  # noqa: BLE001 - a third-party kernel of another type: one line
                raise LawError(f"controller {self.name}: its step does not compile as step(meas, ref, loops, params, state, outputs): "
                               f"{str(exc).splitlines()[0]}") from None
        return self._compiled

    def take_restart(self) -> bool:
        """Whether the next tick is the first (RESTART), and clear that: for a caller that runs the tick itself."""
        restart, self._restart = self._restart, False
        return restart

    @property
    def f_hat(self) -> np.ndarray:
        """The approximation ``f_hat`` (6,) after the last tick (a view of the outputs)."""
        return self.outputs[OUT_F_HAT]

    def step_vector(self, meas: np.ndarray, ref: np.ndarray, loops: int) -> np.ndarray:
        """One tick on packed inputs (the nodes' and tests' path).

        Parameters
        ----------
        meas : ndarray, shape (12,)
            Measured state, the state layout of :mod:`heli_common.signals`.
        ref : ndarray, shape (10,)
            The reference layout of :mod:`heli_common.signals`.
        loops : int
            Bit mask of the loops due (:func:`loop_bits`).

        Returns
        -------
        ndarray
            The law's own output buffer (overwritten by the next call): :data:`OUT_U`, :data:`OUT_S`,
            :data:`OUT_F_HAT`, :data:`OUT_FORCE`, then :attr:`DIAGNOSTICS`.
        """
        if self._restart:
            loops |= RESTART
            self._restart = False
        p, s = self.predictor_params, self.predictor_state
        predictor.predict(p, s, meas, ref, self._predicted_meas, self._predicted_ref)
        type(self).kernel(self._predicted_meas, self._predicted_ref, loops, self.law_params, self.law_state, self.outputs)
        if loops & CONTROL:
            predictor.remember(p, s, self.outputs[OUT_U])
            predictor.cancel_rate_damping(p, self._predicted_meas, self.outputs[OUT_U])
        return self.outputs

    def step(self, x: VehicleState, ref: Reference, loops: Loops = ALL_LOOPS) -> ControlOutput | None:
        """Run the loops due at this tick; the output when the control loop ran."""
        out = self.step_vector(x.pack(self._meas), ref.pack(self._ref), loop_bits(loops))
        return self._output(out) if loops.control else None

    def _output(self, out: np.ndarray) -> ControlOutput:
        return ControlOutput(out[OUT_U].copy(), out[OUT_S].copy(), out[OUT_F_HAT].copy(), out[OUT_FORCE].copy(),
                             {n: out[s].copy() for n, s in self.DIAGNOSTICS.items()})

    def checked_step_vector(self, meas: np.ndarray, ref: np.ndarray, loops: int, tick: int) -> np.ndarray:
        """:meth:`step_vector` with the control loop among ``loops``, a law that raises or gives a
        non-finite ``U`` refused by a :class:`LawError` of one line naming the law and the tick
        (the controller node's path: its inputs packed as they arrive, no objects per tick)."""
        try:
            out = self.step_vector(meas, ref, loops | CONTROL)
        except Exception as exc:  # noqa: BLE001 - any failure of the law's code is the law's refusal
            raise LawError(f"controller {self.name}: raised {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
                           f"at tick {tick}") from None
        u = out[OUT_U].tolist()
        if not all(map(math.isfinite, u)):
            raise LawError(f"controller {self.name}: non-finite U {u} at tick {tick}")
        return out

    def checked_step(self, x: VehicleState, ref: Reference, loops: Loops, tick: int) -> ControlOutput:
        """:meth:`checked_step_vector` on a state and a reference (the control loop always runs)."""
        return self._output(self.checked_step_vector(x.pack(self._meas), ref.pack(self._ref), loop_bits(loops), tick))
