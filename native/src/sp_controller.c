#include "sp_controller.h"

#include <math.h>
#include <string.h>

#include "sp_linalg.h"
#include "sp_structured.h"

sp_status sp_partial_gain(const sp_design *design, unsigned mask, double *gain, double *scratch)
{
    const sp_augmented_system *s = &design->system;
    const size_t n = s->n, m = s->m, k = sp_channel_count(mask);
    double *Cs = scratch, *PeCt = scratch + n * m, *S = scratch + 2 * n * m, *T = Cs;
    size_t a, b, c, i;
    sp_status status;
    if (mask == 0 || mask >= (1u << m)) {
        return SP_ERROR_SIZE;
    }
    if (design->method == SP_METHOD_STRUCTURED) {
        return sp_structured_predictor_gain(s, design->Pe, mask, gain, scratch);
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

void sp_step_matrix(const sp_design *design, double *W, double *scratch)
{
    const sp_augmented_system *s = &design->system;
    const size_t n = s->n, m = s->m, nz = n + m;
    const double *Kc = design->Kc;
    double *Cm = scratch;
    size_t i, j, c;
    /* M = Fa - Ga Kc - Ke (Ca - Dy Kc) into the top-left block of W, Ke beside it. */
    for (c = 0; c < m; ++c) {
        for (j = 0; j < n; ++j) {
            Cm[c * n + j] = s->Ca[c * n + j] - s->Dy[c] * Kc[j];
        }
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            W[i * nz + j] = s->Fa[i * n + j] - s->Ga[i] * Kc[j];
        }
        for (c = 0; c < m; ++c) {
            W[i * nz + n + c] = design->Ke[i * m + c];
        }
    }
    sp_gemm(0, 0, n, n, m, -1.0, design->Ke, m, Cm, n, 1.0, W, nz);
    /* Last row: -Kc [M Ke]. */
    sp_gemv(1, n, nz, -1.0, W, nz, Kc, 0.0, W + n * nz);
}

/* The row of w1(k+Np-1), the one road row a structured gain has (none when Np = 0). */
static int lookahead_row(const sp_augmented_system *s, size_t *row)
{
    if (s->preview_steps < 1) {
        return 0;
    }
    *row = s->n - 2;
    return 1;
}

sp_status sp_preview_controller_create(sp_preview_controller *controller, const sp_design *design,
                                       sp_method method, const sp_allocator *allocator, sp_error *error)
{
    const sp_augmented_system *s;
    size_t n, m, nz, l, p, total, mask;
    double *block, *scratch;
    sp_status status;
    int structured;

    if (controller == NULL || design == NULL || allocator == NULL || design->Kc == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "controller", 0.0);
    }
    if (method != SP_METHOD_STRUCTURED && method != SP_METHOD_DENSE) {
        return sp_fail(error, SP_ERROR_SIZE, "controller step method", (double)method);
    }
    memset(controller, 0, sizeof *controller);
    s = &design->system;
    n = s->n;
    m = s->m;
    nz = n + m;
    l = (size_t)s->delay_steps;
    p = (size_t)s->preview_steps + 1;
    /* The rings need gains with the structured rows only: those of sp_structured_predictor_gain. */
    structured = method == SP_METHOD_STRUCTURED && design->method == SP_METHOD_STRUCTURED;
    /* The partial gains (sum over subsets of n popcount = n m 2^(m-1)) and their scratch; then the
     * dense buffers (W, z, spare, next) or the rings (x, 2 l, 2 p). */
    total = n * m * (SP_CHANNEL_SUBSETS / 2) + 2 * n * m + m * m +
            (structured ? 4 + 2 * l + 2 * p : (n + 1) * nz + 2 * nz + n);
    block = sp_allocate_doubles(allocator, total);
    if (block == NULL) {
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "controller", (double)total);
    }
    controller->block_ = block;
    controller->design = design;
    controller->n = n;
    controller->m = m;
    for (mask = 1; mask + 1 < (1u << m); ++mask) {
        controller->gains[mask] = block;
        block += n * sp_channel_count((unsigned)mask);
    }
    scratch = block;
    block += 2 * n * m + m * m;
    for (mask = 1; mask + 1 < (1u << m); ++mask) {
        status = sp_partial_gain(design, (unsigned)mask, controller->gains[mask], scratch);
        if (status != SP_OK) {
            sp_preview_controller_free(controller, allocator);
            return sp_fail(error, status, "partial predictor gain", (double)mask);
        }
    }
    if (structured) {
        controller->method = SP_METHOD_STRUCTURED;
        controller->x = block; block += 4;
        controller->commands = block; block += 2 * l;
        controller->road = block;
        controller->ring_length[0] = l;
        controller->ring_length[1] = p;
    } else {
        controller->method = SP_METHOD_DENSE;
        controller->W = block; block += (n + 1) * nz;
        controller->z = block; block += nz;
        controller->spare = block; block += nz;
        controller->next = block;
        sp_step_matrix(design, controller->W, scratch);
    }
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
    if (controller->method == SP_METHOD_STRUCTURED) {
        for (i = 0; i < 4; ++i) {
            controller->x[i] = 0.0;
        }
        for (i = 0; i < 2 * controller->ring_length[0]; ++i) {
            controller->commands[i] = 0.0;
        }
        for (i = 0; i < 2 * controller->ring_length[1]; ++i) {
            controller->road[i] = 0.0;
        }
    } else {
        for (i = 0; i < controller->n + controller->m; ++i) {
            controller->z[i] = 0.0;
        }
    }
    controller->command_head = 0;
    controller->road_head = 0;
    controller->command = 0.0;
    controller->step_count = 0;
    for (i = 0; i < SP_MAX_CHANNELS; ++i) {
        controller->dropouts[i] = 0;
    }
}

void sp_preview_controller_estimate(const sp_preview_controller *controller, double *out)
{
    const size_t l = controller->ring_length[0], p = controller->ring_length[1];
    if (controller->method != SP_METHOD_STRUCTURED) {
        memcpy(out, controller->z, controller->n * sizeof(double));
        return;
    }
    memcpy(out, controller->x, 4 * sizeof(double));
    memcpy(out + 4, controller->commands + controller->command_head, l * sizeof(double));
    memcpy(out + 4 + l, controller->road + controller->road_head, p * sizeof(double));
}

void sp_preview_controller_save(const sp_preview_controller *controller, void *storage, size_t heads[2])
{
    const size_t l = controller->ring_length[0], p = controller->ring_length[1];
    unsigned char *out = (unsigned char *)storage;
    heads[0] = controller->command_head;
    heads[1] = controller->road_head;
    if (controller->method != SP_METHOD_STRUCTURED) {
        memcpy(out, controller->z, controller->n * sizeof(double));
        return;
    }
    memcpy(out, controller->x, 4 * sizeof(double));
    memcpy(out + 4 * sizeof(double), controller->commands, l * sizeof(double));
    memcpy(out + (4 + l) * sizeof(double), controller->road, p * sizeof(double));
}

void sp_preview_controller_load(sp_preview_controller *controller, const void *storage, const size_t heads[2])
{
    const size_t l = controller->ring_length[0], p = controller->ring_length[1];
    const unsigned char *in = (const unsigned char *)storage;
    if (controller->method != SP_METHOD_STRUCTURED) {
        memcpy(controller->z, in, controller->n * sizeof(double));
        return;
    }
    controller->command_head = heads[0];
    controller->road_head = heads[1];
    memcpy(controller->x, in, 4 * sizeof(double));
    memcpy(controller->commands, in + 4 * sizeof(double), l * sizeof(double)); /* each value and its copy */
    memcpy(controller->commands + l, in + 4 * sizeof(double), l * sizeof(double));
    memcpy(controller->road, in + (4 + l) * sizeof(double), p * sizeof(double));
    memcpy(controller->road + p, in + (4 + l) * sizeof(double), p * sizeof(double));
}

/* The structured step: xh(k) -> xh(k+1) through the rings, the next command, or SP_ERROR_DIVERGED
 * with nothing changed. available: the channels that arrived. */
static sp_status structured_step(sp_preview_controller *controller, const double *y, unsigned available)
{
    const sp_design *design = controller->design;
    const sp_augmented_system *s = &design->system;
    const sp_discretization *disc = &design->disc;
    const size_t n = s->n, m = s->m, l = controller->ring_length[0], p = controller->ring_length[1];
    const unsigned full = (1u << m) - 1u;
    const double *ca = s->Ca + n; /* the body-acceleration row starts with ca */
    const double *Kc = design->Kc, *Kc_u = Kc + 4, *Kc_w = Kc + 4 + l;
    const double *x = controller->x;
    const double *c = controller->commands + controller->command_head; /* u(k-l) .. u(k-1) */
    const double *w = controller->road + controller->road_head;        /* w1(k) .. w1(k+Np) */
    const double u = controller->command;
    const double applied = l ? c[0] : u; /* the force the model believes in effect on [t_k, t_k+1] */
    const double *gain = available == full ? design->Ke : controller->gains[available];
    const double force_to_acceleration = l ? ca[4] : s->Dy[1]; /* 1/ms, as Ca and Dy hold it */
    double e[SP_MAX_CHANNELS], xn[4], newest = 0.0, command;
    size_t i, j, k = 0, row = 0;
    const int has_row = lookahead_row(s, &row);

    if (available) {  /* the innovation of the channels that arrived */
        const double predicted[SP_MAX_CHANNELS] = {
            x[0], (ca[0] * x[0] + ca[1] * x[1] + ca[2] * x[2] + ca[3] * x[3]) + applied * force_to_acceleration,
            w[p - 1]};
        for (j = 0; j < m; ++j) {
            if (available & (1u << j)) {
                e[k] = y[j] - predicted[j];
                ++k;
            }
        }
    }
    for (i = 0; i < 4; ++i) {
        double sum = disc->F[i * 4] * x[0] + disc->F[i * 4 + 1] * x[1] + disc->F[i * 4 + 2] * x[2] +
                     disc->F[i * 4 + 3] * x[3] + applied * disc->G[i] + w[0] * disc->H[i];
        for (j = 0; j < k; ++j) {
            sum += gain[i * k + j] * e[j];
        }
        xn[i] = sum;
    }
    if (has_row) {  /* w1(k+Np) becomes w1((k+1)+Np-1), updated by its look-ahead reading */
        newest = w[p - 1];
        for (j = 0; j < k; ++j) {
            newest += gain[row * k + j] * e[j];
        }
    }
    /* u(k+1) = -Kc xh(k+1), xh(k+1) = [xn; u(k-l+1) .. u(k); w1(k+1) .. w1(k+Np-1), newest; 0]. */
    command = Kc[0] * xn[0] + Kc[1] * xn[1] + Kc[2] * xn[2] + Kc[3] * xn[3];
    if (l) {
        command += sp_dot(l - 1, Kc_u, c + 1) + Kc_u[l - 1] * u;
    }
    if (has_row) {
        command += sp_dot(p - 2, Kc_w, w + 1) + Kc_w[p - 2] * newest;
    }
    command = -command;
    if (!isfinite(command) || !isfinite(xn[0]) || !isfinite(xn[1]) || !isfinite(xn[2]) || !isfinite(xn[3]) ||
        !isfinite(newest)) {
        controller->rejected_command = command;
        return SP_ERROR_DIVERGED;
    }
    memcpy(controller->x, xn, sizeof xn);
    if (l) {  /* u(k) takes the place of u(k-l), and its copy */
        const size_t head = controller->command_head;
        controller->commands[head] = u;
        controller->commands[head + l] = u;
        controller->command_head = head + 1 == l ? 0 : head + 1;
    }
    {  /* w1(k) leaves, 0 enters as w1(k+1+Np); the previous newest is updated */
        const size_t head = controller->road_head;
        controller->road[head] = 0.0;
        controller->road[head + p] = 0.0;
        controller->road_head = head + 1 == p ? 0 : head + 1;
        if (has_row) {
            const size_t at = head == 0 ? p - 1 : head - 1;
            controller->road[at] = newest;
            controller->road[at + p] = newest;
        }
    }
    controller->command = command;
    return SP_OK;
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
    if (controller->method == SP_METHOD_STRUCTURED) {
        const sp_status status = structured_step(controller, y, available);
        if (status != SP_OK) {
            return status;
        }
    } else if (available == full) {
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
    } else {
        double command;
        int finite;
        sp_predict_step(controller->design, z, controller->command, y, available,
                        available ? controller->gains[available] : NULL, controller->next);
        command = -sp_dot(n, controller->design->Kc, controller->next);
        finite = isfinite(command);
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
