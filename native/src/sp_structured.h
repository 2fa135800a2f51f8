/* The LQG of the augmented system through its structure: a car-sized LQG plus two shift registers
 * (mirrors structured_design.py; its module docstring has the derivation).
 *
 * Notation: xa = [s; w], s = [x; u(k-l) .. u(k-1)] (m = 4 + l), w = [w1(k) .. w1(k+Np)] (p = Np + 1).
 *
 * Control (structured_design.control): the s block of Pc is the input-delay LQ problem, reduced to
 * the delay-free 4 x 4 DARE of (F, G, Q1, Q21 + Q22, cross Q12) with solution P0 and gain K0:
 * Kc_s = K0 T with T = [F^l, F^(l-1) G, .., G] (x(k+l) predicted from s), and
 * Pss = T'P0 T + sum_(j<l) [Xj; ej]' [[Q1, Q12], [Q12', Q21]] [Xj; ej]. The road part follows from the
 * preview-gain recursion v(0) = Pss h, v(j+1) = Acl' v(j) (Acl = Fss - Gs Kc_s, applied through the
 * shift structure of Fss in O(m)): Pc[:, m + j] = v(j+1), Kc_w[j] = Gs'v(j) / r,
 * r = Q21 + Q22 + G'P0 G; Pww row by row, Pww[i, j] = Pww[i-1, j-1] - r Kc_w[i] Kc_w[j].
 * Filter (structured_design.filter_covariance, .road_variances): Pe = diag(Pxx, 0, d) with Pxx the
 * 4 x 4 predictor DARE of (F, C, c H H', Vv), c = Wa Veta / (Wa + Veta) (Wa without the look-ahead
 * sensor), d = c on the road elements already read, Wa on the newest.
 * Predictor gains (structured_design.predictor_gain): Fa Pe Cs'(Cs Pe Cs' + Vs)^-1 from Pxx and d in
 * O(n) per subset of channels; only rows 0..3 and, when Np >= 1, the row of w1(k+Np-1) are non-zero.
 *
 * Cost: O(l^3 + (4 + l)(Np + 1)) plus O(n^2) to write out Pc and Pe; two 4 x 4 DAREs (sp_riccati).
 * The system must be one sp_augment built (its layout is what is read; structured_design.structure_of
 * checks that on the Python side, here sp_augment is the only producer).
 */
#ifndef SP_STRUCTURED_H
#define SP_STRUCTURED_H

#include <stddef.h>

#include "sp_alloc.h"
#include "sp_augment.h"
#include "sp_errors.h"
#include "sp_riccati.h"

/* Kc (n), Ke (n x m), Pc and Pe (n x n, overwritten) of system through the structure; scratch of
 * O(4 + l) x (4 + l) doubles is allocated and released inside. control and filter (may be NULL)
 * receive the 4 x 4 DAREs' iteration counts; error names the equation that failed (the caller may
 * then solve the dense n x n equations, as lqg._gains does). */
sp_status sp_structured_gains(const sp_augmented_system *system, double *Kc, double *Ke, double *Pc, double *Pe,
                              const sp_allocator *allocator, sp_riccati_info *control, sp_riccati_info *filter,
                              sp_error *error);

/* Predictor gain Fa Pe Cs'(Cs Pe Cs' + Vs)^-1 (eq. 47; n x popcount(mask), row-major) of a Pe of the
 * structured form diag(Pxx, 0, d), for the channels in mask (nonzero, within the system's m); reads
 * Pe's car block and road diagonal only (structured_design.predictor_gain). scratch: at least
 * 2 n m + m m doubles. */
sp_status sp_structured_predictor_gain(const sp_augmented_system *system, const double *Pe, unsigned mask,
                                       double *gain, double *scratch);

#endif
