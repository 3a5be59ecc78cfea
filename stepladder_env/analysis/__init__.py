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

Each of the three studies evaluates its candidates as one
:class:`stepladder_env._core.Simulator` batch (N walkers per call, the GIL released), never a
Python loop of single simulations.
"""
