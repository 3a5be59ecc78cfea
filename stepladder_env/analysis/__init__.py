"""The paper's own studies on the batched simulator (issue 5), each a module with a CLI:

- :mod:`~stepladder_env.analysis.param_study` — the forward problem: grids of open-loop
  decorator motions / hip-impulse schedules × physical parameters in one batched run, per point
  walks-or-not, speed, cost of transport, failure, period; heat maps; an optimizer of the
  energy-optimal open-loop regime (``python -m stepladder_env.analysis.param_study``).
- :mod:`~stepladder_env.analysis.limit_cycle` — periodic gaits as fixed points of the
  Poincaré step-to-step map (Newton, finite-difference Jacobian from one batch), multipliers,
  continuation of the passive compass-gait family in the slope γ and its bifurcation diagram
  (``python -m stepladder_env.analysis.limit_cycle``).
- :mod:`~stepladder_env.analysis.identify` — the inverse problem: model and decorator
  parameters from measured angles or video markers (CSV) by batched least squares, with
  confidence intervals (``python -m stepladder_env.analysis.identify``).
- :mod:`~stepladder_env.analysis.walking` — what counts as walking (MODEL.md §9): each
  foot's net, air and ground advance over a window of events, the label (walks, skates,
  mixed, stands, short), the phase sequence and the paper's five-phase cycle. Pure Python,
  used by the evaluator of ``training/``.
- :mod:`~stepladder_env.analysis.decorator_gait` — the search for an open-loop periodic
  decorator gait: CMA-ES over Fourier motions, each scored by the §9 measure
  (``python -m stepladder_env.analysis.decorator_gait``).
- :mod:`~stepladder_env.analysis.stepper` — a decorator controller switched by the feet's
  contacts that walks `StepladderDecorator-v1` (MODEL.md §8), its CMA-ES refinement and its
  record (``python -m stepladder_env.analysis.stepper``).

The studies evaluate their candidates as :class:`stepladder_env._core.Simulator` batches (N
walkers per call, the GIL released: one per cycle length in the parameter study, one per
generation in the searches), never a Python loop of single simulations.
"""
