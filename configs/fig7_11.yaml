# Paper Figs. 7-11: one period of steady oscillation at U = 11, 12 and 14 for uniform and
# graded (n = 5) magnetization, P = 0 and 40: time traces (Fig. 7), phase planes (Fig. 8),
# tip trajectories (Fig. 9), deformed shapes (Fig. 10) and the stress field (Fig. 11, U = 12).
name: fig7_11
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
numerics: paper   # N = 4 on Eq. (19), as in the paper
sweep:
  U: [11, 12, 14]
  P: [0, 40]
  n: [uniform, 5]
outputs: [traces, trajectory, shapes, stress_field, envelope]
