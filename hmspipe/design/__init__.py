"""Design of the magnetization: the polarity pattern lam(s) that delays flutter most, or
that bounds the stress of the cycle above onset (the paper's closing proposal, Sec. 5), over
a smooth finite family, with exact gradients.

The parts: family (the Bernstein patterns), linear (U_cr and its gradient from the
eigenvalue's sensitivity), cycles (a figure of the limit cycle and its gradient from the
linearized shooting system), problem (objective, constraints, SLSQP from several starts, the
KKT certificate) and report (the optimum re-checked at finer N, its JSON and text).
"""

from .cycles import CYCLE_FIGURES, CycleEvaluation, CycleFigure
from .family import FREE, Bernstein, Space
from .linear import DesignError, Evaluation, evaluate, material_derivatives
from .problem import N_SCAN, Bound, Design, converged, kkt_residual, optimize, truncation_of
from .report import checked, described, public

__all__ = ["CYCLE_FIGURES", "FREE", "N_SCAN", "Bernstein", "Bound", "CycleEvaluation",
           "CycleFigure", "Design", "DesignError", "Evaluation", "Space", "checked",
           "converged", "described", "evaluate", "kkt_residual", "material_derivatives",
           "optimize", "public", "truncation_of"]  # fmt: skip
