#include "sp_cost.h"

sp_cost_weights sp_paper_cost_weights(void)
{
    sp_cost_weights weights;
    weights.body_acceleration = 300.0;
    weights.suspension_travel = 2.0;
    weights.tire_deflection = 2.0;
    weights.control_force = 1.0e-4;
    return weights;
}

sp_status sp_check_cost_weights(const sp_cost_weights *weights, sp_error *error)
{
    sp_status status;
    if (weights == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "weights", 0.0);
    }
    if ((status = sp_check_nonnegative("weights.body_acceleration", weights->body_acceleration, error)) != SP_OK ||
        (status = sp_check_nonnegative("weights.suspension_travel", weights->suspension_travel, error)) != SP_OK ||
        (status = sp_check_nonnegative("weights.tire_deflection", weights->tire_deflection, error)) != SP_OK ||
        (status = sp_check_positive("weights.control_force", weights->control_force, error)) != SP_OK) {
        return status;
    }
    return SP_OK;
}

void sp_cost_matrices(const sp_quarter_car *car, const sp_cost_weights *weights, double Q[SP_NX * SP_NX],
                      double N[SP_NX], double *R21, double *R22)
{
    const double ms = car->sprung_mass, rho1 = weights->body_acceleration;
    double ca[SP_NX];
    int i, j;
    sp_body_acceleration_row(car, ca);
    /* Same operation order as numpy: rho1 * outer(ca, ca), then the diagonal added. */
    for (i = 0; i < SP_NX; ++i) {
        for (j = 0; j < SP_NX; ++j) {
            Q[i * SP_NX + j] = rho1 * (ca[i] * ca[j]);
        }
        N[i] = rho1 * ca[i] / ms;
    }
    Q[0] += weights->suspension_travel;
    Q[SP_NX + 1] += weights->tire_deflection;
    *R21 = rho1 / (ms * ms);
    *R22 = weights->control_force;
}
