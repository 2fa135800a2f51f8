#include "sp_lqg.h"

#include <string.h>

#include "sp_linalg.h"
#include "sp_road.h"
#include "sp_structured.h"

sp_status sp_check_design_inputs(const sp_design_inputs *inputs, sp_error *error)
{
    sp_status status;
    if (inputs == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "design inputs", 0.0);
    }
    if ((status = sp_check_quarter_car(&inputs->car, error)) != SP_OK ||
        (status = sp_check_cost_weights(&inputs->weights, error)) != SP_OK ||
        (status = sp_check_positive("sample_time", inputs->sample_time, error)) != SP_OK ||
        (status = sp_check_nonnegative("road.roughness", inputs->roughness, error)) != SP_OK ||
        (status = sp_check_nonnegative("road.speed", inputs->speed, error)) != SP_OK ||
        (status = sp_check_positive("noise.suspension_travel", inputs->sensor_intensity[0], error)) != SP_OK ||
        (status = sp_check_positive("noise.body_acceleration", inputs->sensor_intensity[1], error)) != SP_OK) {
        return status;
    }
    if (inputs->lookahead &&
        (status = sp_check_positive("noise.preview", inputs->preview_intensity, error)) != SP_OK) {
        return status;
    }
    if (inputs->delay_steps < 0 || inputs->delay_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "delay_steps", (double)inputs->delay_steps);
    }
    if (inputs->preview_steps < 0 || inputs->preview_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "preview_steps", (double)inputs->preview_steps);
    }
    if (inputs->lookahead != 0 && inputs->lookahead != 1) {
        return sp_fail(error, SP_ERROR_SIZE, "lookahead", (double)inputs->lookahead);
    }
    if (!inputs->lookahead && inputs->preview_steps != 0) {
        return sp_fail(error, SP_ERROR_LOOKAHEAD, "preview_steps", (double)inputs->preview_steps);
    }
    return SP_OK;
}

sp_status sp_lqg_workspace_create(size_t n, size_t m, const sp_allocator *allocator, sp_lqg_workspace *out)
{
    sp_status status;
    double *p;
    memset(out, 0, sizeof *out);
    status = sp_dare_workspace_create(n, m, allocator, &out->dare);
    if (status != SP_OK) {
        return status;
    }
    p = sp_allocate_doubles(allocator, 2 * n * n + 3 * n * m + m * m + n + 1);
    if (p == NULL) {
        sp_dare_workspace_free(&out->dare, allocator);
        return SP_ERROR_OUT_OF_MEMORY;
    }
    out->block_ = p;
    out->n = n;
    out->m = m;
    out->FaT = p; p += n * n;
    out->W = p; p += n * n;
    out->CaT = p; p += n * m;
    out->PeCt = p; p += n * m;
    out->T = p; p += n * m;
    out->S = p; p += m * m;
    out->PcGa = p; p += n;
    out->R = p;
    return SP_OK;
}

void sp_lqg_workspace_free(sp_lqg_workspace *workspace, const sp_allocator *allocator)
{
    if (workspace == NULL) {
        return;
    }
    sp_dare_workspace_free(&workspace->dare, allocator);
    sp_release(allocator, workspace->block_);
    memset(workspace, 0, sizeof *workspace);
}

sp_status sp_lqg_gains(const sp_augmented_system *system, double *Kc, double *Ke, double *Pc, double *Pe,
                       sp_lqg_workspace *ws, sp_riccati_info *control, sp_riccati_info *filter,
                       sp_error *error)
{
    const size_t n = system->n, m = system->m;
    sp_riccati_info info;
    sp_status status;
    double denominator;
    size_t i, j;

    if (ws == NULL || ws->n < n || ws->m < m) {
        return sp_fail(error, SP_ERROR_SIZE, "LQG workspace", (double)n);
    }
    /* Control DARE; for l = 0 the cross weight Na is scipy's s=. */
    ws->R[0] = system->Ra;
    status = sp_solve_discrete_are(n, 1, system->Fa, system->Ga, system->Qa, ws->R,
                                   system->delay_steps == 0 ? system->Na : NULL, Pc, &ws->dare, &info);
    if (control != NULL) {
        *control = info;
    }
    if (status != SP_OK) {
        return sp_fail(error, status, "control DARE", info.relative_change);
    }
    /* Kc = (Ga'Pc Fa + Na') / (Ra + Ga'Pc Ga) */
    sp_gemv(0, n, n, 1.0, Pc, n, system->Ga, 0.0, ws->PcGa);
    sp_gemv(1, n, n, 1.0, system->Fa, n, ws->PcGa, 0.0, Kc);
    denominator = system->Ra + sp_dot(n, system->Ga, ws->PcGa);
    for (j = 0; j < n; ++j) {
        Kc[j] = (Kc[j] + system->Na[j]) / denominator;
    }

    /* Filter DARE in one-step predictor form: the control DARE of (Fa', Ca', Wa e e', Va). */
    sp_transpose(n, n, system->Fa, n, ws->FaT, n);
    sp_transpose(m, n, system->Ca, n, ws->CaT, m);
    sp_zero(n, n, ws->W, n);
    ws->W[n * n - 1] = system->Wa;
    status = sp_solve_discrete_are(n, m, ws->FaT, ws->CaT, ws->W, system->Va, NULL, Pe, &ws->dare, &info);
    if (filter != NULL) {
        *filter = info;
    }
    if (status != SP_OK) {
        return sp_fail(error, status, "filter DARE", info.relative_change);
    }
    /* Ke = Fa (Pe Ca') S^-1 with S = Ca Pe Ca' + Va symmetric positive definite. */
    sp_gemm(0, 1, n, m, n, 1.0, Pe, n, system->Ca, n, 0.0, ws->PeCt, m);
    sp_gemm(0, 0, m, m, n, 1.0, system->Ca, n, ws->PeCt, m, 0.0, ws->S, m);
    for (i = 0; i < m * m; ++i) {
        ws->S[i] += system->Va[i];
    }
    status = sp_cholesky_factor(m, ws->S, m);
    if (status != SP_OK) {
        return sp_fail(error, status, "innovation covariance", 0.0);
    }
    sp_transpose(n, m, ws->PeCt, m, ws->T, n);            /* T = (Pe Ca')' (m x n) */
    sp_cholesky_solve(m, ws->S, m, n, ws->T, n);          /* T = S^-1 (Pe Ca')' */
    sp_gemm(0, 1, n, m, n, 1.0, system->Fa, n, ws->T, n, 0.0, Ke, m);
    return SP_OK;
}

double sp_performance_index(const sp_augmented_system *system, const double *Kc, const double *Pc,
                            const double *Pe)
{
    const size_t n = system->n;
    double weight = 0.0, quadratic = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {  /* by rows (Pc, Pe symmetric): Ga'Pc Ga over Ga's non-zeros, Kc Pe Kc' */
        if (system->Ga[i] != 0.0) {
            weight += system->Ga[i] * sp_dot(n, Pc + i * n, system->Ga);
        }
        quadratic += Kc[i] * sp_dot(n, Pe + i * n, Kc);
    }
    weight += system->Ra;
    return (Pc[n * n - 1] * system->Wa + weight * quadratic) / system->sample_time;
}

sp_status sp_design_create(const sp_design_inputs *inputs, const sp_allocator *allocator, sp_design *out,
                           sp_error *error)
{
    return sp_design_create_with(inputs, SP_METHOD_STRUCTURED, allocator, out, error);
}

/* lqg._dense_gains: both n x n DAREs with their own workspace. */
static sp_status dense_gains(sp_design *out, const sp_allocator *allocator, sp_error *error)
{
    sp_lqg_workspace workspace;
    sp_status status = sp_lqg_workspace_create(out->system.n, out->system.m, allocator, &workspace);
    if (status != SP_OK) {
        return sp_fail(error, status, "design workspace", (double)out->system.n);
    }
    status = sp_lqg_gains(&out->system, out->Kc, out->Ke, out->Pc, out->Pe, &workspace, &out->control_riccati,
                          &out->filter_riccati, error);
    sp_lqg_workspace_free(&workspace, allocator);
    out->method = SP_METHOD_DENSE;
    return status;
}

sp_status sp_design_create_with(const sp_design_inputs *inputs, sp_method method, const sp_allocator *allocator,
                                sp_design *out, sp_error *error)
{
    double ca[SP_NX];
    sp_status status;
    size_t n, m;
    double *p;

    if (allocator == NULL || out == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "design", 0.0);
    }
    if (method != SP_METHOD_STRUCTURED && method != SP_METHOD_DENSE) {
        return sp_fail(error, SP_ERROR_SIZE, "design method", (double)method);
    }
    memset(out, 0, sizeof *out);
    if ((status = sp_check_design_inputs(inputs, error)) != SP_OK) {
        return status;
    }
    out->inputs = *inputs;
    status = sp_discretize(&inputs->car, &inputs->weights, inputs->sample_time, SP_DEFAULT_DOUBLINGS,
                           &out->disc, error);
    if (status != SP_OK) {
        return status;
    }
    out->road_intensity = sp_road_rate_intensity(inputs->roughness, inputs->speed);
    sp_body_acceleration_row(&inputs->car, ca);
    status = sp_augment(&out->disc, inputs->delay_steps, inputs->preview_steps, inputs->lookahead,
                        out->road_intensity, inputs->sensor_intensity, inputs->preview_intensity, ca,
                        inputs->car.sprung_mass, allocator, &out->system, error);
    if (status != SP_OK) {
        return status;
    }
    n = out->system.n;
    m = out->system.m;
    p = sp_allocate_doubles(allocator, n + n * m + 2 * n * n);
    if (p == NULL) {
        sp_design_free(out, allocator);
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "design", (double)n);
    }
    out->block_ = p;
    out->Kc = p; p += n;
    out->Ke = p; p += n * m;
    out->Pc = p; p += n * n;
    out->Pe = p;

    status = SP_ERROR_RICCATI_NOT_CONVERGED;
    if (method == SP_METHOD_STRUCTURED) {
        out->method = SP_METHOD_STRUCTURED;
        status = sp_structured_gains(&out->system, out->Kc, out->Ke, out->Pc, out->Pe, allocator,
                                     &out->control_riccati, &out->filter_riccati, error);
        /* A 4 x 4 DARE that fails in floating point: the dense one may still be solvable. */
    }
    if (status != SP_OK && status != SP_ERROR_OUT_OF_MEMORY) {
        status = dense_gains(out, allocator, error);
    }
    if (status != SP_OK) {
        sp_design_free(out, allocator);
        return status;
    }
    out->performance_index = sp_performance_index(&out->system, out->Kc, out->Pc, out->Pe);
    return SP_OK;
}

void sp_design_free(sp_design *design, const sp_allocator *allocator)
{
    if (design == NULL) {
        return;
    }
    sp_augmented_system_free(&design->system, allocator);
    sp_release(allocator, design->block_);
    memset(design, 0, sizeof *design);
}
