# Paper Fig. 2 (after Farokhi et al. [13]): the pipe without magnetic particles (P = 0),
# beta 0.142, gamma 18.9, alpha 0.0018; steady-state max/min at the tip against U for
# N = 2, 3 and 4 Galerkin modes.
name: fig2
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
field: {P: 0.0}
numerics: paper   # the paper's basis (Eq. 19); N is the axis
sweep:
  U: 6:16:21
  modes: [2, 3, 4]
outputs: [envelope, linear_ucr]
