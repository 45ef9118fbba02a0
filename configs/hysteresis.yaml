# A subcritical onset: the uniform pipe at P = 80 (beta 0.142, N = 4). Its Hopf point at
# U = 12.3636 is subcritical (first Lyapunov coefficient +3.5e-3; +7.0e-4 at the converged
# Legendre basis) and the unstable cycles fold back to a fold of cycles at U = 12.2844
# (`hmspipe continue --P 80 --U 10:14`). Warm-started sweeps up and down jump at different
# U: up at the Hopf point, down at the fold, within the step of 0.02 (hysteresis).
name: hysteresis
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
field: {P: 80}
numerics: paper   # N = 4 on Eq. (19)
sweep:
  U: 12.2:12.44:13
continuation: {direction: both}
outputs: [envelope]
