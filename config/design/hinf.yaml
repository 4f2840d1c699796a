# Inputs of the H-infinity mixed-sensitivity design (paper section 4), read by
# `wire-sim design hinf`, which writes config/controllers/hinf.yaml. See docs/hinf-design.md.
# Polynomials have the highest power of s first. Units: u is the normalized command
# (1 = 17 N), y_p the wire position (m), frequencies in rad/s.

plant:
  numerator: [5608.0, 7852444.0]                        # eq. (2) (eq. (17) drops a digit: 785244)
  denominator: [1.0, 364.0, 320733.0, 43960000.0, 0.0]  # s (s^3 + 364 s^2 + 320733 s + 43960000)
  output_gain: 200.0     # k_t (rad/m): the loop measures y = k_t y_p, so the law's error_scale is 1/k_t

factorization:
  a: 50.0                # P2 = (s + a)/s (eq. 18), P1 = P / P2 (eq. 17)

weights:
  rho: 1500.0                          # eq. (20)
  sensitivity_poles: [-0.02, -50.0]    # Ŵ_S = rho / ((s + 0.02)(s + 50)); W_S = Ŵ_S P2 = rho / (s (s + 0.02))
  complementary_gain: 8.0e-09          # W_T = (s + 50)^2 / (1000 * 50^3), eq. (19): 1 / (1000 * 50^3)
  complementary_zeros: [-50.0, -50.0]
  # Added: eq. (19) is improper. W_T is divided by (1 + s/p)^2, two poles at -p, unit DC gain;
  # at 538 rad/s (wire resonance) this changes |W_T| by 0.025 dB, at 1000 rad/s by 0.09 dB.
  complementary_proper_pole: 10000.0
  # Added: z3 = eps u. P1 and the T channel W_T P1 are strictly proper, so D12 = 0 and SB10AD
  # refuses the problem; eps makes D12 = [0; 0; eps] full column rank. eps is a real design
  # parameter here (gamma ~ eps: 0.18 at 1e-4, 0.72 at 1e-3, 0.95 at 1.5e-3, 1.16 at 2e-3):
  # 1.5e-3 is the largest round value that keeps the paper's specification (4), gamma < 1.
  control_weight: 1.5e-3

reduction:
  order: 4
  method: balanced_truncation
  slow_mode_limit: 1.0      # rad/s: modes slower than this (the pole at -0.02) are kept exactly
  fast_mode_limit: 5000.0   # rad/s: modes faster than this are residualized (W_T's far poles and
                            # the pole hinfsyn puts between 2e4 and 1e9 rad/s near optimal gamma)

discretization:
  sample_period: 0.0002     # s, the DSP period (section 5)
  method: bilinear          # "The discrete controller is obtained by bilinear transformation"
