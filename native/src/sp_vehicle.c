#include "sp_vehicle.h"

sp_status sp_check_quarter_car(const sp_quarter_car *car, sp_error *error)
{
    sp_status status;
    if (car == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "car", 0.0);
    }
    if ((status = sp_check_positive("sprung_mass", car->sprung_mass, error)) != SP_OK ||
        (status = sp_check_positive("unsprung_mass", car->unsprung_mass, error)) != SP_OK ||
        (status = sp_check_finite("suspension_stiffness", car->suspension_stiffness, error)) != SP_OK ||
        (status = sp_check_finite("suspension_damping", car->suspension_damping, error)) != SP_OK ||
        (status = sp_check_finite("tire_stiffness", car->tire_stiffness, error)) != SP_OK) {
        return status;
    }
    return SP_OK;
}

void sp_body_acceleration_row(const sp_quarter_car *car, double ca[SP_NX])
{
    const double ms = car->sprung_mass, ks = car->suspension_stiffness, cs = car->suspension_damping;
    ca[0] = -ks / ms;
    ca[1] = 0.0;
    ca[2] = -cs / ms;
    ca[3] = cs / ms;
}

void sp_car_matrices(const sp_quarter_car *car, double A[SP_NX * SP_NX], double B[SP_NX], double E[SP_NX],
                     double C[2 * SP_NX], double D[2])
{
    const double ms = car->sprung_mass, mu = car->unsprung_mass;
    const double ks = car->suspension_stiffness, cs = car->suspension_damping, kt = car->tire_stiffness;
    double ca[SP_NX];
    int j;
    sp_body_acceleration_row(car, ca);
    A[0] = 0.0; A[1] = 0.0; A[2] = 1.0; A[3] = -1.0;
    A[4] = 0.0; A[5] = 0.0; A[6] = 0.0; A[7] = 1.0;
    for (j = 0; j < SP_NX; ++j) {
        A[8 + j] = ca[j];
    }
    A[12] = ks / mu; A[13] = -kt / mu; A[14] = cs / mu; A[15] = -cs / mu;
    B[0] = 0.0; B[1] = 0.0; B[2] = 1.0 / ms; B[3] = -1.0 / mu;
    E[0] = 0.0; E[1] = -1.0; E[2] = 0.0; E[3] = 0.0;
    C[0] = 1.0; C[1] = 0.0; C[2] = 0.0; C[3] = 0.0;
    for (j = 0; j < SP_NX; ++j) {
        C[SP_NX + j] = ca[j];
    }
    D[0] = 0.0;
    D[1] = 1.0 / ms;
}
