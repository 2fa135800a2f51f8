#include "sp_augment.h"

#include <string.h>

size_t sp_augmented_dimension(int delay_steps, int preview_steps)
{
    return (size_t)(4 + delay_steps + preview_steps + 1);
}

size_t sp_channel_count(unsigned mask)
{
    size_t count = 0;
    while (mask) {
        count += mask & 1u;
        mask >>= 1;
    }
    return count;
}

size_t sp_road_index(const sp_augmented_system *system)
{
    return (size_t)(4 + system->delay_steps);
}

static sp_status check_steps(int delay_steps, int preview_steps, int lookahead, sp_error *error)
{
    if (delay_steps < 0 || delay_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "delay_steps", (double)delay_steps);
    }
    if (preview_steps < 0 || preview_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "preview_steps", (double)preview_steps);
    }
    if (lookahead != 0 && lookahead != 1) {
        return sp_fail(error, SP_ERROR_SIZE, "lookahead", (double)lookahead);
    }
    if (!lookahead && preview_steps != 0) {
        return sp_fail(error, SP_ERROR_LOOKAHEAD, "preview_steps", (double)preview_steps);
    }
    return SP_OK;
}

sp_status sp_augment(const sp_discretization *disc, int delay_steps, int preview_steps, int lookahead,
                     double road_intensity, const double sensor_intensity[2], double preview_intensity,
                     const double body_acceleration_row[SP_NX], double sprung_mass,
                     const sp_allocator *allocator, sp_augmented_system *out, sp_error *error)
{
    const int l = delay_steps;
    size_t n, m, iu, iw, i, j, total;
    double *p, Ts;
    sp_status status;

    if (disc == NULL || sensor_intensity == NULL || body_acceleration_row == NULL || allocator == NULL ||
        out == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "augment", 0.0);
    }
    memset(out, 0, sizeof *out);
    if ((status = check_steps(delay_steps, preview_steps, lookahead, error)) != SP_OK ||
        (status = sp_check_positive("sample_time", disc->sample_time, error)) != SP_OK ||
        (status = sp_check_nonnegative("road_intensity", road_intensity, error)) != SP_OK ||
        (status = sp_check_positive("noise.suspension_travel", sensor_intensity[0], error)) != SP_OK ||
        (status = sp_check_positive("noise.body_acceleration", sensor_intensity[1], error)) != SP_OK ||
        (status = sp_check_positive("sprung_mass", sprung_mass, error)) != SP_OK) {
        return status;
    }
    if (lookahead && (status = sp_check_positive("noise.preview", preview_intensity, error)) != SP_OK) {
        return status;
    }
    for (j = 0; j < SP_NX; ++j) {
        if ((status = sp_check_finite("body_acceleration_row", body_acceleration_row[j], error)) != SP_OK) {
            return status;
        }
    }

    Ts = disc->sample_time;
    n = sp_augmented_dimension(delay_steps, preview_steps);
    m = lookahead ? 3 : 2;
    iu = 4;
    iw = 4 + (size_t)l; /* first command, first road element */
    total = 2 * n * n + 4 * n + m * n + m + m * m;
    p = sp_allocate_doubles(allocator, total);
    if (p == NULL) {
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "augmented system", (double)total);
    }
    out->block_ = p;
    out->Fa = p; p += n * n;
    out->Qa = p; p += n * n;
    out->Ga = p; p += n;
    out->Na = p; p += n;
    out->force_row = p; p += n;
    out->Ca = p; p += m * n;
    out->Dy = p; p += m;
    out->Va = p; p += m * m;
    out->n = n;
    out->m = m;
    out->delay_steps = delay_steps;
    out->preview_steps = preview_steps;
    out->lookahead = lookahead;
    out->sample_time = Ts;

    /* The allocator zero-fills: only the nonzero entries are written. */
    for (i = 0; i < 4; ++i) {
        for (j = 0; j < 4; ++j) {
            out->Fa[i * n + j] = disc->F[i * 4 + j];
        }
        out->Fa[i * n + iw] = disc->H[i];
    }
    if (l) {
        for (i = 0; i < 4; ++i) {
            out->Fa[i * n + iu] = disc->G[i];
        }
        for (i = iu; i + 1 < iw; ++i) {
            out->Fa[i * n + i + 1] = 1.0;  /* the command block shifts */
        }
        out->Ga[iw - 1] = 1.0;
        out->force_row[iu] = 1.0;
    } else {
        for (i = 0; i < 4; ++i) {
            out->Ga[i] = disc->G[i];
        }
    }
    for (i = iw; i + 1 < n; ++i) {
        out->Fa[i * n + i + 1] = 1.0;      /* the preview block shifts */
    }

    out->Ca[0] = 1.0;
    for (j = 0; j < 4; ++j) {
        out->Ca[n + j] = body_acceleration_row[j];
    }
    if (lookahead) {
        out->Ca[2 * n + n - 1] = 1.0;
    }
    if (l) {
        out->Ca[n + iu] = 1.0 / sprung_mass;
    } else {
        out->Dy[1] = 1.0 / sprung_mass;
    }

    for (i = 0; i < 4; ++i) {
        for (j = 0; j < 4; ++j) {
            out->Qa[i * n + j] = disc->Q1[i * 4 + j];
        }
    }
    if (l) {
        for (i = 0; i < 4; ++i) {
            out->Qa[i * n + iu] = disc->Q12[i];
            out->Qa[iu * n + i] = disc->Q12[i];
        }
        out->Qa[iu * n + iu] = disc->Q21;
        out->Ra = disc->Q22;
    } else {
        for (i = 0; i < 4; ++i) {
            out->Na[i] = disc->Q12[i];
        }
        out->Ra = disc->Q22 + disc->Q21;
    }

    out->Va[0] = sensor_intensity[0] / Ts;
    out->Va[m + 1] = sensor_intensity[1] / Ts;
    if (lookahead) {
        out->Va[2 * m + 2] = preview_intensity / Ts;
    }
    out->Wa = road_intensity / Ts;
    out->force_direct = l ? 0.0 : 1.0;
    return SP_OK;
}

void sp_augmented_system_free(sp_augmented_system *system, const sp_allocator *allocator)
{
    if (system == NULL) {
        return;
    }
    sp_release(allocator, system->block_);
    memset(system, 0, sizeof *system);
}
