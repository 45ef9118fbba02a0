# Paper Fig. 6 converged: the cases of fig6.yaml (steady-state max/min against U, uniform and
# graded n = 5, P = 0 and 40) with N chosen for each to meet a relative error of 1e-3 (the
# default target, on the Legendre basis). Each line along U is swept upward and every case
# starts its ladder from its neighbour's N and cycle (continuation: up), so that a case
# costs three runs near its own N. Beside fig6.yaml (the paper's N = 4): at P = 40 the N = 4
# cycles are up to 30 % too large and past U = 14.87 turn into a torus and chaos that the
# converged pipe does not have (docs/converged_branches.md).
name: fig6_converged
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
sweep:
  U: 6:16:41
  P: [0, 40]
  n: [uniform, 5]
continuation: {direction: up}
outputs: [envelope, linear_ucr]
