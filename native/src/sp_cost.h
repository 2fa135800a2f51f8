/* The quadratic ride cost of eqs. 23-24 and its weights (mirrors cost.py).
 *
 * J = lim 1/Tf E int rho1 zs''^2 + rho2 (zs - zu)^2 + rho3 (zu - z0)^2 + rho4 u(t)^2 dt, written on
 * the state as x'Qx + 2 x'N u(t - lambda) + R21 u(t - lambda)^2 + R22 u(t)^2.
 */
#ifndef SP_COST_H
#define SP_COST_H

#include "sp_errors.h"
#include "sp_vehicle.h"

typedef struct sp_cost_weights {
    double body_acceleration; /* rho1 (s^4/m^2 per cost unit) */
    double suspension_travel; /* rho2 (1/m^2) */
    double tire_deflection;   /* rho3 (1/m^2) */
    double control_force;     /* rho4 (1/N^2) */
} sp_cost_weights;

/* The paper's weights 300, 2, 2, 1e-4 (CostWeights()). */
sp_cost_weights sp_paper_cost_weights(void);

/* What the numerics need: every weight finite and >= 0 (the Riccati doubling assumes a
 * positive semidefinite state weight) and control_force > 0 (Ra is inverted). */
sp_status sp_check_cost_weights(const sp_cost_weights *weights, sp_error *error);

/* Q (4 x 4), N (4), R21, R22 of eq. 24: Q = rho1 ca'ca + diag(rho2, rho3, 0, 0), N = rho1 ca'/ms,
 * R21 = rho1/ms^2, R22 = rho4. (The paper prints q34 as -rho1 cs/ms^2; it is -rho1 cs^2/ms^2,
 * which is what rho1 ca'ca gives.) */
void sp_cost_matrices(const sp_quarter_car *car, const sp_cost_weights *weights, double Q[SP_NX * SP_NX],
                      double N[SP_NX], double *R21, double *R22);

#endif
