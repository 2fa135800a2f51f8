#include "sp_structured.h"

#include <string.h>

#include "sp_linalg.h"

#define NX 4
#define TILE 32 /* of the transposing copies */

/* The car-sized pieces of a system (structured_design.Blocks), contiguous. */
typedef struct blocks {
    double F[NX * NX], G[NX], H[NX], Q1[NX * NX], Q12[NX], R0, Q21;
    double C[2 * NX], Vv[4], Wa, seen;
} blocks;

static void blocks_of(const sp_augmented_system *s, blocks *b)
{
    const size_t n = s->n, iw = sp_road_index(s), k = s->m;
    const int l = s->delay_steps;
    size_t i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            b->F[i * NX + j] = s->Fa[i * n + j];
            b->Q1[i * NX + j] = s->Qa[i * n + j];
        }
        b->H[i] = s->Fa[i * n + iw];
        b->G[i] = l ? s->Fa[i * n + NX] : s->Ga[i];
        b->Q12[i] = l ? s->Qa[i * n + NX] : s->Na[i];
        b->C[i] = s->Ca[i];
        b->C[NX + i] = s->Ca[n + i];
    }
    b->Q21 = l ? s->Qa[NX * n + NX] : 0.0;
    b->R0 = l ? b->Q21 + s->Ra : s->Ra;  /* Q21 + Q22 either way: the cost of the force in effect */
    b->Vv[0] = s->Va[0];
    b->Vv[1] = s->Va[1];
    b->Vv[2] = s->Va[k];
    b->Vv[3] = s->Va[k + 1];
    b->Wa = s->Wa;
    if (s->lookahead) {
        const double veta = s->Va[2 * k + 2];
        b->seen = s->Wa * veta / (s->Wa + veta);  /* what is left of a road sample after its reading */
    } else {
        b->seen = s->Wa;
    }
}

/* out = Acl' v = Fss' v - Kc_s (Gs'v) through the shift structure of Fss (m = 4 + l entries);
 * returns Gs'v. */
static double closed_loop_transposed(const blocks *b, int l, const double *Kc_s, const double *v, double *out)
{
    const size_t m = NX + (size_t)l;
    double gv;
    size_t i, j;
    for (j = 0; j < NX; ++j) {
        double sum = 0.0;
        for (i = 0; i < NX; ++i) {
            sum += b->F[i * NX + j] * v[i];
        }
        out[j] = sum;
    }
    if (l) {
        out[NX] = b->G[0] * v[0] + b->G[1] * v[1] + b->G[2] * v[2] + b->G[3] * v[3];
        for (j = NX + 1; j < m; ++j) {
            out[j] = v[j - 1];
        }
        gv = v[m - 1];
    } else {
        gv = b->G[0] * v[0] + b->G[1] * v[1] + b->G[2] * v[2] + b->G[3] * v[3];
    }
    for (j = 0; j < m; ++j) {
        out[j] -= Kc_s[j] * gv;
    }
    return gv;
}

/* structured_design.control: Kc (n) and Pc (n x n, fully written). */
static sp_status control(const sp_augmented_system *s, const blocks *b, double *Kc, double *Pc, double *X,
                         double *Xn, double *QX, double *v, double *vn, sp_dare_workspace *ws,
                         sp_riccati_info *info)
{
    const int l = s->delay_steps;
    const size_t n = s->n, m = NX + (size_t)l, p = (size_t)s->preview_steps + 1;
    double P0[NX * NX], P0G[NX], K0[NX], r;
    double *Kc_w = Kc + m;
    size_t i, j, a, c, jj;
    sp_status status;

    status = sp_solve_discrete_are(NX, 1, b->F, b->G, b->Q1, &b->R0, b->Q12, P0, ws, info);
    if (status != SP_OK) {
        return status;
    }
    sp_gemv(0, NX, NX, 1.0, P0, NX, b->G, 0.0, P0G);
    r = b->R0 + sp_dot(NX, b->G, P0G);
    for (j = 0; j < NX; ++j) {
        double sum = b->Q12[j];
        for (i = 0; i < NX; ++i) {
            sum += P0G[i] * b->F[i * NX + j];
        }
        K0[j] = sum / r;
    }
    /* X (4 x m) runs through Xj, x(k+j) from s, j = 0 .. l: X0 = [I 0], X(j+1) = F Xj + G e(4+j).
     * Xj has 4 + j non-zero columns. Pss (into Pc's top-left block) accumulates the costs of the
     * first l steps, which s alone decides. */
    sp_zero(n, n, Pc, n);
    sp_zero(NX, m, X, m);
    for (i = 0; i < NX; ++i) {
        X[i * m + i] = 1.0;
    }
    for (j = 0; j < (size_t)l; ++j) {
        const size_t cols = NX + j, u = NX + j;  /* Xj's columns; u(k-l+j)'s index */
        sp_gemm(0, 0, NX, cols, NX, 1.0, b->Q1, NX, X, m, 0.0, QX, m);
        sp_gemm(1, 0, cols, cols, NX, 1.0, X, m, QX, m, 1.0, Pc, n);  /* Xj' Q1 Xj */
        for (a = 0; a < cols; ++a) {                                   /* Xj' Q12 ej' and its transpose */
            const double t = X[a] * b->Q12[0] + X[m + a] * b->Q12[1] + X[2 * m + a] * b->Q12[2] +
                             X[3 * m + a] * b->Q12[3];
            Pc[a * n + u] += t;
            Pc[u * n + a] += t;
        }
        Pc[u * n + u] += b->Q21;
        sp_gemm(0, 0, NX, cols, NX, 1.0, b->F, NX, X, m, 0.0, Xn, m);
        for (i = 0; i < NX; ++i) {
            Xn[i * m + u] = b->G[i];
        }
        memcpy(X, Xn, NX * m * sizeof(double));
    }
    /* X is now T = X_l: Kc_s = K0 T, Pss += T' P0 T. */
    sp_gemv(1, NX, m, 1.0, X, m, K0, 0.0, Kc);
    sp_gemm(0, 0, NX, m, NX, 1.0, P0, NX, X, m, 0.0, QX, m);
    sp_gemm(1, 0, m, m, NX, 1.0, X, m, QX, m, 1.0, Pc, n);
    sp_symmetrize(m, Pc, n);

    /* The road chain: v(0) = Pss h, v(j+1) = Acl' v(j); Pc[:m, m + j] = v(j+1), Kc_w[j] = Gs'v(j) / r,
     * and a_j = h'v(j), kept in Pww's first row until it is formed. */
    for (a = 0; a < m; ++a) {
        v[a] = Pc[a * n] * b->H[0] + Pc[a * n + 1] * b->H[1] + Pc[a * n + 2] * b->H[2] + Pc[a * n + 3] * b->H[3];
    }
    for (j = 0; j < p; ++j) {
        double *swap;
        Pc[m * n + m + j] = sp_dot(NX, b->H, v);
        Kc_w[j] = closed_loop_transposed(b, l, Kc, v, vn) / r;
        for (a = 0; a < m; ++a) {
            Pc[a * n + m + j] = vn[a];
            Pc[(m + j) * n + a] = vn[a];
        }
        swap = v;
        v = vn;
        vn = swap;
    }
    /* Pww: first row a_j - r Kc_w[0] Kc_w[j], then Pww[i, j] = Pww[i-1, j-1] - r Kc_w[i] Kc_w[j] (the
     * upper triangle row by row), then the lower triangle by symmetry, in tiles (rows of n apart). */
    for (jj = 0; jj < p; ++jj) {
        Pc[m * n + m + jj] -= r * Kc_w[0] * Kc_w[jj];
    }
    for (i = 1; i < p; ++i) {
        double *row = Pc + (m + i) * n + m;
        const double *above = Pc + (m + i - 1) * n + m;
        for (c = i; c < p; ++c) {
            row[c] = above[c - 1] - r * Kc_w[i] * Kc_w[c];
        }
    }
    for (i = 0; i < p; i += TILE) {
        for (jj = i; jj < p; jj += TILE) {
            const size_t rows = i + TILE < p ? i + TILE : p, cols = jj + TILE < p ? jj + TILE : p;
            for (a = i; a < rows; ++a) {
                for (c = a + 1 > jj ? a + 1 : jj; c < cols; ++c) {
                    Pc[(m + c) * n + m + a] = Pc[(m + a) * n + m + c];
                }
            }
        }
    }
    return SP_OK;
}

/* structured_design.filter_covariance: Pe = diag(Pxx, 0, road_variances) (n x n, fully written). */
static sp_status filter_covariance(const sp_augmented_system *s, const blocks *b, double *Pe,
                                   sp_dare_workspace *ws, sp_riccati_info *info)
{
    const size_t n = s->n, iw = sp_road_index(s);
    double FT[NX * NX], CT[NX * 2], W[NX * NX], Pxx[NX * NX];
    size_t i, j;
    sp_status status;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            FT[i * NX + j] = b->F[j * NX + i];
            W[i * NX + j] = b->seen * b->H[i] * b->H[j];
        }
        CT[i * 2] = b->C[i];
        CT[i * 2 + 1] = b->C[NX + i];
    }
    status = sp_solve_discrete_are(NX, 2, FT, CT, W, b->Vv, NULL, Pxx, ws, info);
    if (status != SP_OK) {
        return status;
    }
    sp_symmetrize(NX, Pxx, NX);
    sp_zero(n, n, Pe, n);
    sp_copy(NX, NX, Pxx, NX, Pe, n);
    for (i = iw; i + 1 < n; ++i) {  /* structured_design.road_variances */
        Pe[i * n + i] = b->seen;
    }
    Pe[n * n - 1] = b->Wa;
    return SP_OK;
}

sp_status sp_structured_predictor_gain(const sp_augmented_system *s, const double *Pe, unsigned mask,
                                       double *gain, double *scratch)
{
    const size_t n = s->n, m = s->m, k = sp_channel_count(mask), iw = sp_road_index(s);
    const int l = s->delay_steps;
    double *PeCt = scratch, *T = scratch + n * m, *S = scratch + 2 * n * m;
    size_t a, b, c, i, j;
    sp_status status;
    if (mask == 0 || mask >= (1u << m)) {
        return SP_ERROR_SIZE;
    }
    /* PeCt (n x k): the car rows Pxx Cs[:, :4]', the road rows d_i Cs[:, iw + i]', the rest 0. */
    sp_zero(n, k, PeCt, k);
    for (c = 0, a = 0; c < m; ++c) {
        const double *row = s->Ca + c * n;
        if (!(mask & (1u << c))) {
            continue;
        }
        for (i = 0; i < NX; ++i) {
            PeCt[i * k + a] = Pe[i * n] * row[0] + Pe[i * n + 1] * row[1] + Pe[i * n + 2] * row[2] +
                              Pe[i * n + 3] * row[3];
        }
        for (i = iw; i < n; ++i) {
            PeCt[i * k + a] = Pe[i * n + i] * row[i];
        }
        ++a;
    }
    /* S = Cs[:, :4] PeCt[:4] + Cs[:, iw:] PeCt[iw:] + Vs (k x k). */
    for (c = 0, a = 0; c < m; ++c) {
        const double *row = s->Ca + c * n;
        if (!(mask & (1u << c))) {
            continue;
        }
        for (i = 0, b = 0; i < m; ++i) {
            double sum;
            if (!(mask & (1u << i))) {
                continue;
            }
            sum = row[0] * PeCt[b] + row[1] * PeCt[k + b] + row[2] * PeCt[2 * k + b] + row[3] * PeCt[3 * k + b];
            for (j = iw; j < n; ++j) {
                sum += row[j] * PeCt[j * k + b];
            }
            S[a * k + b] = sum + s->Va[c * m + i];
            ++b;
        }
        ++a;
    }
    status = sp_cholesky_factor(k, S, k);
    if (status != SP_OK) {
        return status;
    }
    sp_transpose(n, k, PeCt, k, T, n);   /* T = (Pe Cs')' (k x n) */
    sp_cholesky_solve(k, S, k, n, T, n); /* T = S^-1 (Pe Cs')' */
    /* gain = Fa T' through the shift structure (AugmentedSystem.transition with no command). */
    for (a = 0; a < k; ++a) {
        const double *z = T + a * n;
        for (i = 0; i < NX; ++i) {
            const double *F = s->Fa + i * n;
            gain[i * k + a] = F[0] * z[0] + F[1] * z[1] + F[2] * z[2] + F[3] * z[3] +
                              (l ? F[NX] * z[NX] : 0.0) + F[iw] * z[iw];
        }
        for (i = NX; i < iw; ++i) {
            gain[i * k + a] = i + 1 < iw ? z[i + 1] : 0.0;  /* the command chain; its newest is Ga's */
        }
        for (i = iw; i + 1 < n; ++i) {
            gain[i * k + a] = z[i + 1];
        }
        gain[(n - 1) * k + a] = 0.0;
    }
    return SP_OK;
}

sp_status sp_structured_gains(const sp_augmented_system *s, double *Kc, double *Ke, double *Pc, double *Pe,
                              const sp_allocator *allocator, sp_riccati_info *control_info,
                              sp_riccati_info *filter_info, sp_error *error)
{
    const size_t n = s->n, m = s->m, mx = NX + (size_t)s->delay_steps;
    sp_riccati_info info = {0, 0.0};
    sp_dare_workspace ws;
    blocks b;
    double *p, *X, *Xn, *QX, *v, *vn, *scratch;
    sp_status status;

    if (control_info != NULL) {
        *control_info = info;
    }
    if (filter_info != NULL) {
        *filter_info = info;
    }
    status = sp_dare_workspace_create(NX, 2, allocator, &ws);
    if (status != SP_OK) {
        return sp_fail(error, status, "design workspace", (double)NX);
    }
    p = sp_allocate_doubles(allocator, 3 * NX * mx + 2 * mx + 2 * n * m + m * m);
    if (p == NULL) {
        sp_dare_workspace_free(&ws, allocator);
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "design workspace", (double)mx);
    }
    X = p;
    Xn = X + NX * mx;
    QX = Xn + NX * mx;
    v = QX + NX * mx;
    vn = v + mx;
    scratch = vn + mx;
    blocks_of(s, &b);

    status = control(s, &b, Kc, Pc, X, Xn, QX, v, vn, &ws, &info);
    if (control_info != NULL) {
        *control_info = info;
    }
    if (status != SP_OK) {
        status = sp_fail(error, status, "control DARE", info.relative_change);
    } else if (!sp_all_finite(1, n, Kc, n) || !sp_all_finite(n, n, Pc, n)) {
        status = sp_fail(error, SP_ERROR_RICCATI_NOT_CONVERGED, "control DARE", info.relative_change);
    }
    if (status == SP_OK) {
        status = filter_covariance(s, &b, Pe, &ws, &info);
        if (filter_info != NULL) {
            *filter_info = info;
        }
        if (status != SP_OK) {
            status = sp_fail(error, status, "filter DARE", info.relative_change);
        }
    }
    if (status == SP_OK) {
        status = sp_structured_predictor_gain(s, Pe, (1u << m) - 1u, Ke, scratch);
        if (status != SP_OK) {
            status = sp_fail(error, status, "innovation covariance", 0.0);
        } else if (!sp_all_finite(n, m, Ke, m)) {
            status = sp_fail(error, SP_ERROR_RICCATI_NOT_CONVERGED, "filter DARE", info.relative_change);
        }
    }
    sp_release(allocator, p);
    sp_dare_workspace_free(&ws, allocator);
    return status;
}
