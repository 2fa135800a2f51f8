#include "sp_controller.h"

#include <math.h>
#include <string.h>

#include "sp_linalg.h"

static size_t popcount(unsigned mask)
{
    size_t count = 0;
    while (mask) {
        count += mask & 1u;
        mask >>= 1;
    }
    return count;
}

sp_status sp_partial_gain(const sp_design *design, unsigned mask, double *gain, double *scratch)
{
    const sp_augmented_system *s = &design->system;
    const size_t n = s->n, m = s->m, k = popcount(mask);
    double *Cs = scratch, *PeCt = scratch + n * m, *S = scratch + 2 * n * m, *T = Cs;
    size_t a, b, c, i;
    sp_status status;
    if (mask == 0 || mask >= (1u << m)) {
        return SP_ERROR_SIZE;
    }
    /* Cs: the rows of Ca of the arrived channels, in channel order. */
    for (c = 0, a = 0; c < m; ++c) {
        if (mask & (1u << c)) {
            memcpy(Cs + a * n, s->Ca + c * n, n * sizeof(double));
            ++a;
        }
    }
    sp_gemm(0, 1, n, k, n, 1.0, design->Pe, n, Cs, n, 0.0, PeCt, k);
    sp_gemm(0, 0, k, k, n, 1.0, Cs, n, PeCt, k, 0.0, S, k);
    for (c = 0, a = 0; c < m; ++c) {
        if (!(mask & (1u << c))) {
            continue;
        }
        for (i = 0, b = 0; i < m; ++i) {
            if (mask & (1u << i)) {
                S[a * k + b] += s->Va[c * m + i];
                ++b;
            }
        }
        ++a;
    }
    status = sp_cholesky_factor(k, S, k);
    if (status != SP_OK) {
        return status;
    }
    sp_transpose(n, k, PeCt, k, T, n);                   /* T = (Pe Cs')' (k x n), over Cs */
    sp_cholesky_solve(k, S, k, n, T, n);
    sp_gemm(0, 1, n, k, n, 1.0, s->Fa, n, T, n, 0.0, gain, k);
    return SP_OK;
}

void sp_predict_step(const sp_design *design, const double *xh, double command, const double *y, unsigned mask,
                     const double *gain, double *next)
{
    const sp_augmented_system *s = &design->system;
    const sp_discretization *disc = &design->disc;
    const size_t n = s->n, m = s->m, l = (size_t)s->delay_steps, iw = 4 + l;
    const double *ca = s->Ca + n; /* the body-acceleration row starts with ca */
    const double applied = l ? xh[4] : command; /* force the model believes in effect on [t_k, t_k+1] */
    double predicted[SP_MAX_CHANNELS], innovation[SP_MAX_CHANNELS];
    size_t i, j, c, k;

    predicted[0] = xh[0];
    predicted[1] = (ca[0] * xh[0] + ca[1] * xh[1] + ca[2] * xh[2] + ca[3] * xh[3]) +
                   applied / design->inputs.car.sprung_mass;
    if (m > 2) {
        predicted[2] = xh[n - 1];
    }
    for (i = 0; i < 4; ++i) {
        double sum = 0.0;
        for (j = 0; j < 4; ++j) {
            sum += disc->F[i * 4 + j] * xh[j];
        }
        next[i] = sum + applied * disc->G[i] + xh[iw] * disc->H[i];
    }
    if (l) {
        for (i = 4; i + 1 < iw; ++i) {
            next[i] = xh[i + 1];
        }
        next[iw - 1] = command;
    }
    for (i = iw; i + 1 < n; ++i) {
        next[i] = xh[i + 1];
    }
    next[n - 1] = 0.0;
    if (mask == 0) {
        return;
    }
    for (c = 0, k = 0; c < m; ++c) {
        if (mask & (1u << c)) {
            innovation[k++] = y[c] - predicted[c];
        }
    }
    for (i = 0; i < n; ++i) {
        double sum = 0.0;
        for (c = 0; c < k; ++c) {
            sum += innovation[c] * gain[i * k + c];
        }
        next[i] += sum;
    }
}

sp_status sp_preview_controller_create(sp_preview_controller *controller, const sp_design *design,
                                       const sp_allocator *allocator, sp_error *error)
{
    const sp_augmented_system *s;
    size_t n, m, nz, total, mask, i, j, c;
    double *p, *Cm, *scratch, *Kc;
    sp_status status;

    if (controller == NULL || design == NULL || allocator == NULL || design->Kc == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "controller", 0.0);
    }
    memset(controller, 0, sizeof *controller);
    s = &design->system;
    n = s->n;
    m = s->m;
    nz = n + m;
    /* W, z, spare, next, the partial gains (sum over subsets of n popcount = n m 2^(m-1)), and
     * scratch for the construction (Ca - Dy Kc and sp_partial_gain's). */
    total = (n + 1) * nz + 2 * nz + n + n * m * (SP_CHANNEL_SUBSETS / 2) + 2 * n * m + m * m + m * n;
    p = sp_allocate_doubles(allocator, total);
    if (p == NULL) {
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "controller", (double)total);
    }
    controller->block_ = p;
    controller->design = design;
    controller->n = n;
    controller->m = m;
    controller->W = p; p += (n + 1) * nz;
    controller->z = p; p += nz;
    controller->spare = p; p += nz;
    controller->next = p; p += n;
    for (mask = 1; mask + 1 < (1u << m); ++mask) {
        controller->gains[mask] = p;
        p += n * popcount((unsigned)mask);
    }
    scratch = p; p += 2 * n * m + m * m;
    Cm = p;

    for (mask = 1; mask + 1 < (1u << m); ++mask) {
        status = sp_partial_gain(design, (unsigned)mask, controller->gains[mask], scratch);
        if (status != SP_OK) {
            sp_preview_controller_free(controller, allocator);
            return sp_fail(error, status, "partial predictor gain", (double)mask);
        }
    }

    /* M = Fa - Ga Kc - Ke (Ca - Dy Kc) into the top-left block of W, Ke beside it. */
    Kc = design->Kc;
    for (c = 0; c < m; ++c) {
        for (j = 0; j < n; ++j) {
            Cm[c * n + j] = s->Ca[c * n + j] - s->Dy[c] * Kc[j];
        }
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            controller->W[i * nz + j] = s->Fa[i * n + j] - s->Ga[i] * Kc[j];
        }
        for (c = 0; c < m; ++c) {
            controller->W[i * nz + n + c] = design->Ke[i * m + c];
        }
    }
    sp_gemm(0, 0, n, n, m, -1.0, design->Ke, m, Cm, n, 1.0, controller->W, nz);
    /* Last row: -Kc [M Ke]. */
    sp_gemv(1, n, nz, -1.0, controller->W, nz, Kc, 0.0, controller->W + n * nz);
    sp_preview_controller_reset(controller);
    return SP_OK;
}

void sp_preview_controller_free(sp_preview_controller *controller, const sp_allocator *allocator)
{
    if (controller == NULL) {
        return;
    }
    sp_release(allocator, controller->block_);
    memset(controller, 0, sizeof *controller);
}

void sp_preview_controller_reset(sp_preview_controller *controller)
{
    size_t i;
    for (i = 0; i < controller->n + controller->m; ++i) {
        controller->z[i] = 0.0;
    }
    controller->command = 0.0;
    controller->step_count = 0;
    for (i = 0; i < SP_MAX_CHANNELS; ++i) {
        controller->dropouts[i] = 0;
    }
}

const double *sp_preview_controller_estimate(const sp_preview_controller *controller)
{
    return controller->z;
}

sp_status sp_preview_controller_step(sp_preview_controller *controller, const double *y, unsigned *dropped)
{
    const size_t n = controller->n, m = controller->m;
    const unsigned full = (1u << m) - 1u;
    unsigned available = 0;
    size_t c;
    double *z = controller->z;

    for (c = 0; c < m; ++c) {
        if (isfinite(y[c])) {
            available |= 1u << c;
        }
    }
    if (dropped != NULL) {
        *dropped = full & ~available;
    }
    if (available == full) {
        double *spare = controller->spare;
        for (c = 0; c < m; ++c) {
            z[n + c] = y[c];
        }
        /* The product of one buffer goes into the head of the other, [xh(k+1); u(k+1)]. */
        sp_gemv(0, n + 1, n + m, 1.0, controller->W, n + m, z, 0.0, spare);
        if (!isfinite(spare[n])) {
            controller->rejected_command = spare[n];
            return SP_ERROR_DIVERGED;
        }
        controller->command = spare[n];
        controller->spare = z;
        controller->z = spare;
        controller->step_count += 1;
        return SP_OK;
    }
    sp_predict_step(controller->design, z, controller->command, y, available,
                    available ? controller->gains[available] : NULL, controller->next);
    {
        const double command = -sp_dot(n, controller->design->Kc, controller->next);
        int finite = isfinite(command);
        for (c = 0; c < n && finite; ++c) {
            finite = isfinite(controller->next[c]);
        }
        if (!finite) {
            controller->rejected_command = command;
            return SP_ERROR_DIVERGED;
        }
        memcpy(z, controller->next, n * sizeof(double));
        controller->command = command;
    }
    controller->step_count += 1;
    for (c = 0; c < m; ++c) {
        if (!(available & (1u << c))) {
            controller->dropouts[c] += 1;
        }
    }
    return SP_OK;
}
