/* Discretization of the plant and the cost by precise integration (mirrors discretize.py;
 * eqs. 20, 25-39).
 *
 * Over one sample with the force and the road rate held, x(k+1) = F x + G u(k-l) + H w1(k), and
 * the cost of one sample is x'Q1 x + 2 x'Q12 u(k-l) + Q21 u(k-l)^2 + Q22 u(k)^2. All integrals are
 * computed on tau = Ts / 2^Nk by a Taylor series and then doubled Nk times; F is carried as F - I
 * through the doublings so that the small increment is never rounded against the identity.
 * Everything here is 4 x 4 (row-major) and lives in fixed-size arrays: no allocation.
 */
#ifndef SP_DISCRETIZE_H
#define SP_DISCRETIZE_H

#include "sp_cost.h"
#include "sp_errors.h"
#include "sp_vehicle.h"

/* Taylor terms kept on tau; with ||A tau|| <= 0.1 the first dropped term is below 1e-18. */
#define SP_TAYLOR_ORDER 12
/* Nk of the paper. */
#define SP_DEFAULT_DOUBLINGS 10

/* Sampled plant and cost of one sample time (SI units). */
typedef struct sp_discretization {
    double F[SP_NX * SP_NX];  /* exp(A Ts) */
    double G1[SP_NX * SP_NX]; /* int_0^Ts exp(A t) dt */
    double Z[SP_NX * SP_NX];  /* int_0^Ts G1(t) dt */
    double G[SP_NX];          /* G1 B, force input (per N) */
    double H[SP_NX];          /* G1 E, road-rate input (per m/s) */
    double Q1[SP_NX * SP_NX]; /* int F'QF */
    double Q12[SP_NX];        /* int F'QG + G1'N */
    double Q21;               /* int G'QG + 2 B'Z'N + R21 Ts */
    double Q22;               /* R22 Ts */
    double sample_time;       /* Ts (s) */
} sp_discretization;

/* F - I, G1, Z, Q1, W12, W22 over one sample of the 4-state A with state weight Q.
 * W12 = int_0^Ts F(t)'Q G1(t) dt and W22 = int_0^Ts G1(t)'Q G1(t) dt are the input-free forms
 * of Q12t and Q21t (Q12t = W12 B, Q21t = B'W22 B). doublings is Nk; doublings are added while
 * ||A tau||_1 > 0.1 (only for unusually stiff parameters). sample_time > 0, 0 <= doublings <= 60
 * (checked by sp_discretize). */
void sp_precise_integration(const double A[SP_NX * SP_NX], const double Q[SP_NX * SP_NX], double sample_time,
                            int doublings, double Ta[SP_NX * SP_NX], double G1[SP_NX * SP_NX],
                            double Z[SP_NX * SP_NX], double Q1[SP_NX * SP_NX], double W12[SP_NX * SP_NX],
                            double W22[SP_NX * SP_NX]);

/* Doublings to add so that ||A tau||_1 <= 0.1. */
int sp_extra_doublings(const double A[SP_NX * SP_NX], double tau);

/* Sample the quarter car and its cost at sample_time (s) with doublings = Nk (paper: 10). */
sp_status sp_discretize(const sp_quarter_car *car, const sp_cost_weights *weights, double sample_time,
                        int doublings, sp_discretization *out, sp_error *error);

#endif
